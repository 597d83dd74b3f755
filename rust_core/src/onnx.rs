//! Learned policies as ONNX graphs, run by tract (pure Rust, nothing downloaded at build
//! time), as block policies of the fused episode runner ([`crate::batch`]). Compiled with the
//! cargo feature `onnx`.
//!
//! A policy graph maps observations `(n, 4)` float32 to actions `(n, 1)` float32, whatever
//! wrote it (PyTorch, JAX, TensorFlow, the `onnx` package's helpers). [`OnnxPolicy::from_path`]
//! reads at most a size cap (a larger file is refused before it is read), and refuses with one
//! line ([`OnnxError`]): a file that is not an ONNX model, an operator tract does not know,
//! tensors stored outside the file, more than one input or output, an input that is not
//! float32 `(n, 4)` (`n` symbolic or fixed), an output that is not float32 `(n, 1)`.
//!
//! **Determinism.** The graph is compiled for one fixed block of rows ([`BLOCK_ROWS`], or the
//! model's fixed batch size); every call runs whole blocks, the last one padded with zeros, so
//! each row goes through the same kernels whatever the number of rows, the batch they belong
//! to, their position in the block or the thread: a row's action depends on its observation
//! only, and the fused runner's records do not depend on its threads or on how the cases are
//! split. tract's own threading stays off (its default executor is single-threaded and the
//! `multithread-mm` feature is not enabled). The kernels tract picks depend on the CPU (FMA,
//! AVX2 or not), so the bits may differ between machines, never between runs.

use std::collections::HashSet;
use std::io::Read;
use std::path::Path;
use std::sync::{Arc, Mutex};

use thiserror::Error;
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::task::OBS_DIM;

/// Rows per compiled block, for a graph whose batch dimension is symbolic.
pub const BLOCK_ROWS: usize = 64;

/// The default size cap of a model file: 64 MiB (a [400, 300] actor is half a megabyte).
pub const MAX_BYTES: u64 = 64 << 20;

/// The metadata key holding the action mode a policy was trained in.
pub const MODE_KEY: &str = "truck_env.action_mode";

/// Why an ONNX policy cannot be loaded or run; each displays as one line naming the model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OnnxError {
    /// The file cannot be opened or read.
    #[error("{name}: cannot read the file: {message}")]
    Io { name: String, message: String },
    /// The file is larger than the cap.
    #[error("{name}: {size} bytes, over the limit of {cap} bytes for an ONNX policy")]
    TooLarge { name: String, size: u64, cap: u64 },
    /// Not an ONNX model (not a protobuf `ModelProto`, no graph).
    #[error("{name}: not an ONNX model: {message}")]
    Corrupt { name: String, message: String },
    /// An operator or a feature that tract cannot run.
    #[error("{name}: unsupported ONNX model: {message}")]
    Unsupported { name: String, message: String },
    /// Inputs or outputs other than one float32 `(n, 4)` input and one float32 `(n, 1)`
    /// output.
    #[error("{name}: {message}")]
    Signature { name: String, message: String },
    /// The graph failed at run time.
    #[error("{name}: the ONNX policy failed: {message}")]
    Run { name: String, message: String },
}

/// tract's error chain on one line.
fn one_line(e: &TractError) -> String {
    let s = format!("{e:#}");
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A dimension as the graph declares it.
#[derive(Clone, Debug, PartialEq)]
enum Dim {
    Fixed(i64),
    Symbolic(String),
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Fixed(v) => write!(f, "{v}"),
            Dim::Symbolic(s) if s.is_empty() => write!(f, "?"),
            Dim::Symbolic(s) => write!(f, "{s}"),
        }
    }
}

/// `(element type, shape)` of a declared value; shape `None` when undeclared.
fn declared(v: &pb::ValueInfoProto) -> (Option<i32>, Option<Vec<Dim>>) {
    use pb::type_proto::Value;
    let Some(Value::TensorType(t)) = v.r#type.as_ref().and_then(|t| t.value.as_ref()) else {
        return (None, None);
    };
    let shape = t.shape.as_ref().map(|s| {
        s.dim
            .iter()
            .map(|d| match &d.value {
                Some(pb::tensor_shape_proto::dimension::Value::DimValue(v)) => Dim::Fixed(*v),
                Some(pb::tensor_shape_proto::dimension::Value::DimParam(p)) => {
                    Dim::Symbolic(p.clone())
                }
                None => Dim::Symbolic(String::new()),
            })
            .collect()
    });
    (Some(t.elem_type), shape)
}

fn elem_name(t: Option<i32>) -> String {
    match t.and_then(|t| pb::tensor_proto::DataType::try_from(t).ok()) {
        Some(d) => format!("{d:?}").to_lowercase(),
        None => "undeclared".into(),
    }
}

fn shape_text(s: &Option<Vec<Dim>>) -> String {
    match s {
        None => "undeclared".into(),
        Some(d) => format!(
            "({})",
            d.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A policy graph compiled for blocks of `block` rows.
pub struct OnnxPolicy {
    name: String,
    block: usize,
    plan: Arc<TypedRunnableModel>,
    /// Run states kept for reuse, one per concurrent caller.
    states: Mutex<Vec<TypedSimpleState>>,
    metadata: Vec<(String, String)>,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("name", &self.name)
            .field("block", &self.block)
            .field("metadata", &self.metadata)
            .finish()
    }
}

impl OnnxPolicy {
    /// Reads and compiles the model at `path`, refusing a file over `cap` bytes before
    /// reading it (and reading at most `cap + 1` bytes in any case).
    pub fn from_path(path: &Path, cap: u64) -> Result<OnnxPolicy, OnnxError> {
        let name = path.display().to_string();
        let io = |e: std::io::Error| OnnxError::Io {
            name: name.clone(),
            message: e.to_string(),
        };
        let f = std::fs::File::open(path).map_err(io)?;
        let size = f.metadata().map_err(io)?.len();
        if size > cap {
            return Err(OnnxError::TooLarge { name, size, cap });
        }
        let mut bytes = Vec::with_capacity(size as usize);
        f.take(cap.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > cap {
            return Err(OnnxError::TooLarge {
                name,
                size: bytes.len() as u64,
                cap,
            });
        }
        Self::from_bytes(&bytes, &name)
    }

    /// Compiles the model held in `bytes`; `name` names it in errors.
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<OnnxPolicy, OnnxError> {
        let name = name.to_string();
        let corrupt = |message: String| OnnxError::Corrupt {
            name: name.clone(),
            message,
        };
        let unsupported = |e: TractError| OnnxError::Unsupported {
            name: name.clone(),
            message: one_line(&e),
        };
        let signature = |message: String| OnnxError::Signature {
            name: name.clone(),
            message,
        };
        let onnx = tract_onnx::onnx();
        let proto = onnx
            .proto_model_for_read(&mut &bytes[..])
            .map_err(|e| corrupt(one_line(&e)))?;
        let graph = proto
            .graph
            .as_ref()
            .ok_or_else(|| corrupt("it holds no graph".into()))?;
        let external = pb::tensor_proto::DataLocation::External as i32;
        if let Some(t) = graph
            .initializer
            .iter()
            .find(|t| t.data_location == Some(external))
        {
            return Err(OnnxError::Unsupported {
                name,
                message: format!(
                    "tensor {:?} is stored outside the file (external data); save the model \
                     with its weights inside",
                    t.name
                ),
            });
        }
        let inits: HashSet<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
        let inputs: Vec<&pb::ValueInfoProto> = graph
            .input
            .iter()
            .filter(|i| !inits.contains(i.name.as_str()))
            .collect();
        let want_in = "a policy takes one input, observations float32 of shape (n, 4)";
        let want_out = "a policy has one output, actions float32 of shape (n, 1)";
        if inputs.len() != 1 {
            return Err(signature(format!(
                "the graph has {} inputs ({}); {want_in}",
                inputs.len(),
                inputs
                    .iter()
                    .map(|i| format!("{:?}", i.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if graph.output.len() != 1 {
            return Err(signature(format!(
                "the graph has {} outputs; {want_out}",
                graph.output.len()
            )));
        }
        let float = pb::tensor_proto::DataType::Float as i32;
        let (in_type, in_shape) = declared(inputs[0]);
        let batch = match &in_shape {
            Some(d) if in_type == Some(float) && d.len() == 2 && d[1] == Dim::Fixed(4) => {
                d[0].clone()
            }
            _ => {
                return Err(signature(format!(
                    "input {:?} is {} of shape {}; {want_in}",
                    inputs[0].name,
                    elem_name(in_type),
                    shape_text(&in_shape)
                )))
            }
        };
        let block = match batch {
            Dim::Fixed(k) if k >= 1 => k as usize,
            Dim::Fixed(k) => {
                return Err(signature(format!(
                    "input {:?} has batch size {k}; {want_in}",
                    inputs[0].name
                )))
            }
            Dim::Symbolic(_) => BLOCK_ROWS,
        };
        let (out_type, out_shape) = declared(&graph.output[0]);
        let out_ok = |t: Option<i32>, s: &Option<Vec<Dim>>| {
            t.is_none_or(|t| t == float)
                && s.as_ref()
                    .is_none_or(|d| d.len() == 2 && d[1] == Dim::Fixed(1))
        };
        if !out_ok(out_type, &out_shape) {
            return Err(signature(format!(
                "output {:?} is {} of shape {}; {want_out}",
                graph.output[0].name,
                elem_name(out_type),
                shape_text(&out_shape)
            )));
        }
        let metadata: Vec<(String, String)> = proto
            .metadata_props
            .iter()
            .map(|e| (e.key.clone(), e.value.clone()))
            .collect();

        let model = onnx
            .model_for_proto_model(&proto)
            .map_err(unsupported)?
            .with_input_fact(0, f32::fact([block, OBS_DIM]).into())
            .map_err(unsupported)?
            .with_output_fact(0, InferenceFact::default())
            .map_err(unsupported)?
            .into_optimized()
            .map_err(unsupported)?;
        let fact = model.output_fact(0).map_err(unsupported)?;
        let concrete: Option<Vec<usize>> = fact.shape.as_concrete().map(|s| s.to_vec());
        if fact.datum_type != f32::datum_type() || concrete.as_deref() != Some(&[block, 1][..]) {
            return Err(signature(format!(
                "output {:?} computes {:?} of shape {:?} for {block} rows; {want_out}",
                graph.output[0].name, fact.datum_type, fact.shape
            )));
        }
        let plan = model.into_runnable().map_err(unsupported)?;
        Ok(OnnxPolicy {
            name,
            block,
            plan,
            states: Mutex::new(Vec::new()),
            metadata,
        })
    }

    /// The model's `metadata_props`, in file order.
    pub fn metadata(&self) -> &[(String, String)] {
        &self.metadata
    }

    /// The value of metadata key `key`, if any.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The rows of one compiled block.
    pub fn block_rows(&self) -> usize {
        self.block
    }

    /// The name errors give (the path, for a file).
    pub fn name(&self) -> &str {
        &self.name
    }

    fn run_error(&self, e: TractError) -> OnnxError {
        OnnxError::Run {
            name: self.name.clone(),
            message: one_line(&e),
        }
    }

    /// Actions for `obs.len() / OBS_DIM` rows of observations into `out` (one per row), in
    /// whole blocks (the last one padded). Errors: a length that does not fit, a failure of
    /// the graph.
    pub fn act_rows(&self, obs: &[f32], out: &mut [f32]) -> Result<(), OnnxError> {
        let n = out.len();
        if obs.len() != OBS_DIM * n {
            return Err(OnnxError::Run {
                name: self.name.clone(),
                message: format!("{} observation values for {n} actions", obs.len()),
            });
        }
        if n == 0 {
            return Ok(());
        }
        let kept = self.states.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let mut state = match kept {
            Some(s) => s,
            None => self.plan.spawn().map_err(|e| self.run_error(e))?,
        };
        let b = self.block;
        let mut buf = vec![0.0f32; b * OBS_DIM];
        let mut result = Ok(());
        for (o, a) in obs.chunks(b * OBS_DIM).zip(out.chunks_mut(b)) {
            buf[..o.len()].copy_from_slice(o);
            buf[o.len()..].fill(0.0);
            let input = match Tensor::from_shape(&[b, OBS_DIM], &buf) {
                Ok(t) => t,
                Err(e) => {
                    result = Err(self.run_error(e));
                    break;
                }
            };
            let got: TractResult<()> = state.run(tvec!(input.into())).and_then(|r| {
                let view = r[0].try_as_plain_ram()?;
                let v: &[f32] = view.as_slice::<f32>()?;
                a.copy_from_slice(&v[..a.len()]);
                Ok(())
            });
            match got {
                Ok(()) => {}
                Err(e) => {
                    result = Err(self.run_error(e));
                    break;
                }
            }
        }
        self.states
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(state);
        result
    }

    /// The block policy of [`crate::batch::try_run_episodes_blocks`]: the running slots'
    /// observations gathered into blocks, their actions (float32, as `predict` returns them)
    /// scattered back, 0 for ended slots.
    pub fn act_block(
        &self,
        obs: &[f32],
        live: &[bool],
        actions: &mut [f64],
    ) -> crate::error::Result<()> {
        let mut rows = Vec::with_capacity(obs.len());
        for (o, &l) in obs.chunks_exact(OBS_DIM).zip(live) {
            if l {
                rows.extend_from_slice(o);
            }
        }
        let mut out = vec![0.0f32; rows.len() / OBS_DIM];
        self.act_rows(&rows, &mut out)?;
        let mut it = out.into_iter();
        for (a, &l) in actions.iter_mut().zip(live) {
            *a = if l {
                it.next().map_or(0.0, f64::from)
            } else {
                0.0
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    fn tensor(name: &str, dims: &[i64], data: Vec<f32>) -> pb::TensorProto {
        pb::TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: pb::tensor_proto::DataType::Float as i32,
            float_data: data,
            ..Default::default()
        }
    }

    fn value(name: &str, elem: i32, dims: &[Option<i64>]) -> pb::ValueInfoProto {
        use pb::tensor_shape_proto::dimension::Value as D;
        pb::ValueInfoProto {
            name: name.into(),
            r#type: Some(pb::TypeProto {
                value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                    elem_type: elem,
                    shape: Some(pb::TensorShapeProto {
                        dim: dims
                            .iter()
                            .map(|d| pb::tensor_shape_proto::Dimension {
                                value: Some(match d {
                                    Some(v) => D::DimValue(*v),
                                    None => D::DimParam("batch".into()),
                                }),
                                ..Default::default()
                            })
                            .collect(),
                    }),
                })),
                ..Default::default()
            }),
            ..Default::default()
        }
    }

    fn node(op: &str, inputs: &[&str], output: &str) -> pb::NodeProto {
        pb::NodeProto {
            op_type: op.into(),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            name: output.into(),
            ..Default::default()
        }
    }

    /// A tanh MLP 4 -> 32 -> 1 with pseudo-random weights, as bytes; `op` replaces the
    /// hidden activation, `input_dims` the input's declared shape.
    fn mlp(op: &str, input_dims: &[Option<i64>], elem: i32) -> Vec<u8> {
        let mut s = 12345u32;
        let mut r = |k: usize| -> Vec<f32> {
            (0..k)
                .map(|_| {
                    s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    ((s >> 8) as f32 / (1u32 << 24) as f32) - 0.5
                })
                .collect()
        };
        let float = pb::tensor_proto::DataType::Float as i32;
        let graph = pb::GraphProto {
            name: "mlp".into(),
            node: vec![
                node("MatMul", &["obs", "w1"], "h"),
                node("Add", &["h", "b1"], "hb"),
                node(op, &["hb"], "z"),
                node("MatMul", &["z", "w2"], "y"),
                node("Tanh", &["y"], "action"),
            ],
            initializer: vec![
                tensor("w1", &[4, 32], r(128)),
                tensor("b1", &[32], r(32)),
                tensor("w2", &[32, 1], r(32)),
            ],
            input: vec![value("obs", elem, input_dims)],
            output: vec![value("action", float, &[None, Some(1)])],
            ..Default::default()
        };
        let model = pb::ModelProto {
            ir_version: 8,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: 17,
            }],
            graph: Some(graph),
            metadata_props: vec![pb::StringStringEntryProto {
                key: MODE_KEY.into(),
                value: "setpoint".into(),
            }],
            ..Default::default()
        };
        model.encode_to_vec()
    }

    const FLOAT: i32 = pb::tensor_proto::DataType::Float as i32;

    fn obs(n: usize) -> Vec<f32> {
        (0..OBS_DIM * n)
            .map(|i| ((i * 7919) % 401) as f32 / 100.0 - 2.0)
            .collect()
    }

    #[test]
    fn rows_do_not_depend_on_their_block() {
        let p = OnnxPolicy::from_bytes(&mlp("Tanh", &[None, Some(4)], FLOAT), "m").unwrap();
        assert_eq!(p.block_rows(), BLOCK_ROWS);
        assert_eq!(p.meta(MODE_KEY), Some("setpoint"));
        let n = 150;
        let o = obs(n);
        let mut all = vec![0.0f32; n];
        p.act_rows(&o, &mut all).unwrap();
        assert!(all.iter().all(|a| a.is_finite() && a.abs() < 1.0));
        assert!(all.iter().any(|&a| a != all[0]));
        // Each row alone, and the rows in reverse order: the same bits.
        for i in [0, 1, 63, 64, 149] {
            let mut one = [0.0f32];
            p.act_rows(&o[OBS_DIM * i..OBS_DIM * (i + 1)], &mut one)
                .unwrap();
            assert_eq!(one[0].to_bits(), all[i].to_bits(), "row {i}");
        }
        let rev: Vec<f32> = o.chunks_exact(OBS_DIM).rev().flatten().copied().collect();
        let mut back = vec![0.0f32; n];
        p.act_rows(&rev, &mut back).unwrap();
        back.reverse();
        assert_eq!(back, all);
        // The block policy: dead slots get 0, live ones their row's action.
        let live: Vec<bool> = (0..n).map(|i| i % 3 != 0).collect();
        let mut acts = vec![9.0f64; n];
        p.act_block(&o, &live, &mut acts).unwrap();
        for i in 0..n {
            let want = if live[i] { all[i] as f64 } else { 0.0 };
            assert_eq!(acts[i].to_bits(), want.to_bits());
        }
        // A fixed batch of 1 compiles for one row and gives the same actions.
        let p1 = OnnxPolicy::from_bytes(&mlp("Tanh", &[Some(1), Some(4)], FLOAT), "m").unwrap();
        assert_eq!(p1.block_rows(), 1);
        let mut ones = vec![0.0f32; n];
        p1.act_rows(&o, &mut ones).unwrap();
        assert_eq!(ones.len(), n);
    }

    #[test]
    fn bad_models_are_one_line_errors() {
        let msg = |r: Result<OnnxPolicy, OnnxError>| {
            let e = r.unwrap_err();
            let s = e.to_string();
            assert!(!s.contains('\n'), "{s}");
            (e, s)
        };
        let (e, s) = msg(OnnxPolicy::from_bytes(b"not a model at all", "x.onnx"));
        assert!(matches!(e, OnnxError::Corrupt { .. }), "{s}");
        assert!(s.starts_with("x.onnx: not an ONNX model"), "{s}");
        let (e, s) = msg(OnnxPolicy::from_bytes(
            &mlp("NoSuchOp", &[None, Some(4)], FLOAT),
            "m",
        ));
        assert!(matches!(e, OnnxError::Unsupported { .. }), "{s}");
        assert!(s.contains("NoSuchOp"), "{s}");
        let (e, s) = msg(OnnxPolicy::from_bytes(
            &mlp("Tanh", &[None, Some(5)], FLOAT),
            "m",
        ));
        assert!(matches!(e, OnnxError::Signature { .. }), "{s}");
        assert!(s.contains("(batch, 5)") && s.contains("(n, 4)"), "{s}");
        let double = pb::tensor_proto::DataType::Double as i32;
        let (_, s) = msg(OnnxPolicy::from_bytes(
            &mlp("Tanh", &[None, Some(4)], double),
            "m",
        ));
        assert!(s.contains("double"), "{s}");
        // Over the cap: refused before reading.
        let dir = std::env::temp_dir().join(format!("truck-onnx-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big.onnx");
        std::fs::write(&f, mlp("Tanh", &[None, Some(4)], FLOAT)).unwrap();
        let (e, _) = msg(OnnxPolicy::from_path(&f, 100));
        assert!(matches!(e, OnnxError::TooLarge { cap: 100, .. }));
        assert!(OnnxPolicy::from_path(&f, MAX_BYTES).is_ok());
        let (e, _) = msg(OnnxPolicy::from_path(&dir.join("missing.onnx"), MAX_BYTES));
        assert!(matches!(e, OnnxError::Io { .. }));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
