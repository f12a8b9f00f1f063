//! A trained policy as an ONNX model, normalisation inside, so that any
//! ONNX runtime drives the excavator from raw observations.
//!
//! The model is written by a small hand-written protobuf encoder rather
//! than an `onnx`/`prost` dependency: it needs a handful of message types
//! and fields of `onnx.proto` (field numbers quoted beside each use), and
//! the binary stays self-contained. The exported graph is checked against
//! the Rust forward pass with ONNX Runtime in `tests/it/ppo_onnx.rs`.

use std::path::Path;

use super::checkpoint::{LayerFile, PolicyFile};
use super::PpoError;

/// ONNX IR version of the model (ONNX 1.10+ reads it; ORT 1.10+ runs it).
pub const IR_VERSION: u64 = 8;
/// Default-domain opset: 13 is the first with Clip's bounds as inputs
/// and still old enough for every runtime the project meets.
pub const OPSET: u64 = 13;
/// `ModelProto.producer_name`.
pub const PRODUCER: &str = "excaval";

/// The policy as an ONNX model (serialised `ModelProto`).
///
/// Input `obs`: float32 `[batch, obs_dim]`, raw observations (`batch` is
/// symbolic). Outputs, both float32:
/// - `action`: `[batch, act_dim]`, the deterministic action (the actor's
///   mean), each component in [−1, 1] — what [`super::Policy::act`]
///   returns;
/// - `value`: `[batch, 1]`, the critic's estimate of the normalised
///   return, from the same normalised observation.
///
/// Graph: `Clip(Sub(obs, mean) / √(var + eps), ±obs_clip)`, then per
/// network `Gemm(x, W, b, transB = 1)` with `Elu(α = 1)` after every layer
/// but the last, and `Clip(·, −1, 1)` on the actor. `√(var + eps)` is
/// computed once here in f64; every constant is a float32 initializer.
///
/// The file is checked first ([`PolicyFile::policy`]), so a file with
/// inconsistent shapes or non-finite numbers is refused with the same
/// error as when it is loaded.
pub fn policy_onnx(file: &PolicyFile) -> Result<Vec<u8>, PpoError> {
    file.policy()?;
    if !(file.obs_eps.is_finite() && file.obs_eps >= 0.0) {
        return Err(PpoError::Config(format!("obs_eps {}", file.obs_eps)));
    }
    if !(file.obs_clip.is_finite() && file.obs_clip > 0.0) {
        return Err(PpoError::Config(format!("obs_clip {}", file.obs_clip)));
    }
    let mut g = Graph::default();
    let std: Vec<f64> = file
        .obs_var
        .iter()
        .map(|v| (v + file.obs_eps).sqrt())
        .collect();
    g.init("obs_mean", &[file.obs_dim], &file.obs_mean);
    g.init("obs_std", &[file.obs_dim], &std);
    g.init("obs_lo", &[], &[-file.obs_clip]);
    g.init("obs_hi", &[], &[file.obs_clip]);
    g.init("act_lo", &[], &[-1.0]);
    g.init("act_hi", &[], &[1.0]);
    g.node("Sub", &["obs", "obs_mean"], "obs_centred", &[]);
    g.node("Div", &["obs_centred", "obs_std"], "obs_scaled", &[]);
    g.node("Clip", &["obs_scaled", "obs_lo", "obs_hi"], "obs_norm", &[]);
    let mean = g.mlp("actor", &file.actor, "obs_norm");
    g.node("Clip", &[&mean, "act_lo", "act_hi"], "action", &[]);
    let value = g.mlp("critic", &file.critic, "obs_norm");
    // Identity gives the critic's output its public name without the mlp
    // builder knowing about graph outputs.
    g.node("Identity", &[&value], "value", &[]);

    let mut graph = Msg::default();
    for n in g.nodes {
        graph.msg(1, n); // GraphProto.node
    }
    graph.string(2, "policy"); // GraphProto.name
    for t in g.inits {
        graph.msg(5, t); // GraphProto.initializer
    }
    graph.msg(11, value_info("obs", file.obs_dim)); // GraphProto.input
    graph.msg(12, value_info("action", file.act_dim)); // GraphProto.output
    graph.msg(12, value_info("value", 1));

    let mut opset = Msg::default();
    opset.string(1, ""); // OperatorSetIdProto.domain: the default one
    opset.varint(2, OPSET); // OperatorSetIdProto.version
    let mut model = Msg::default();
    model.varint(1, IR_VERSION); // ModelProto.ir_version
    model.string(2, PRODUCER); // ModelProto.producer_name
    model.string(3, env!("CARGO_PKG_VERSION")); // ModelProto.producer_version
    model.string(
        6, // ModelProto.doc_string
        &format!(
            "excaval PPO policy: obs [batch, {}] raw -> action [batch, {}] in [-1, 1], value [batch, 1]; seed {}, {} steps",
            file.obs_dim, file.act_dim, file.seed, file.global_step
        ),
    );
    model.msg(7, graph); // ModelProto.graph
    model.msg(8, opset); // ModelProto.opset_import
    Ok(model.0)
}

/// Write [`policy_onnx`]'s model to `path` (conventionally `*.onnx`).
pub fn save_policy_onnx(file: &PolicyFile, path: &Path) -> Result<(), PpoError> {
    let bytes = policy_onnx(file)?;
    std::fs::write(path, bytes)
        .map_err(|e| PpoError::Config(format!("writing {}: {e}", path.display())))
}

/// Nodes and initializers, in the order they are added (already
/// topological: each node reads only what an earlier one wrote).
#[derive(Default)]
struct Graph {
    nodes: Vec<Msg>,
    inits: Vec<Msg>,
}

/// An attribute value of a node.
enum Attr {
    Float(f32),
    Int(i64),
}

impl Graph {
    /// A float32 initializer (`TensorProto`) of shape `dims` (empty: a
    /// scalar), `data` row-major.
    fn init(&mut self, name: &str, dims: &[usize], data: &[f64]) {
        debug_assert_eq!(dims.iter().product::<usize>(), data.len());
        let mut t = Msg::default();
        for &d in dims {
            t.varint(1, d as u64); // TensorProto.dims
        }
        t.varint(2, TENSOR_FLOAT); // TensorProto.data_type
        t.string(8, name); // TensorProto.name
                           // raw_data: little-endian float32, the compact form ONNX documents.
        let raw: Vec<u8> = data
            .iter()
            .flat_map(|&v| (v as f32).to_le_bytes())
            .collect();
        t.bytes(9, &raw); // TensorProto.raw_data
        self.inits.push(t);
    }

    /// One node of the default domain, named after its output.
    fn node(&mut self, op: &str, inputs: &[&str], output: &str, attrs: &[(&str, Attr)]) {
        let mut n = Msg::default();
        for i in inputs {
            n.string(1, i); // NodeProto.input
        }
        n.string(2, output); // NodeProto.output
        n.string(3, output); // NodeProto.name
        n.string(4, op); // NodeProto.op_type
        for (name, value) in attrs {
            let mut a = Msg::default();
            a.string(1, name); // AttributeProto.name
            match *value {
                Attr::Float(f) => {
                    a.fixed32(2, f.to_bits()); // AttributeProto.f
                    a.varint(20, ATTR_FLOAT); // AttributeProto.type
                }
                Attr::Int(i) => {
                    a.varint(3, i as u64); // AttributeProto.i (two's complement)
                    a.varint(20, ATTR_INT);
                }
            }
            n.msg(5, a); // NodeProto.attribute
        }
        self.nodes.push(n);
    }

    /// Dense layers `prefix.{k}` on `input`, ELU after all but the last;
    /// returns the name of the last layer's output.
    fn mlp(&mut self, prefix: &str, layers: &[LayerFile], input: &str) -> String {
        let mut x = input.to_string();
        for (k, l) in layers.iter().enumerate() {
            let (w, b) = (format!("{prefix}.{k}.w"), format!("{prefix}.{k}.b"));
            let flat: Vec<f64> = l.w.iter().flatten().copied().collect();
            self.init(&w, &[l.w.len(), l.w[0].len()], &flat);
            self.init(&b, &[l.b.len()], &l.b);
            let z = format!("{prefix}.{k}.z");
            // W is [out][in] as nn.Linear holds it, so Gemm transposes B.
            self.node("Gemm", &[&x, &w, &b], &z, &[("transB", Attr::Int(1))]);
            x = z;
            if k + 1 < layers.len() {
                let h = format!("{prefix}.{k}.h");
                self.node("Elu", &[&x], &h, &[("alpha", Attr::Float(1.0))]);
                x = h;
            }
        }
        x
    }
}

/// `TensorProto.DataType.FLOAT`.
const TENSOR_FLOAT: u64 = 1;
/// `AttributeProto.AttributeType.FLOAT`.
const ATTR_FLOAT: u64 = 1;
/// `AttributeProto.AttributeType.INT`.
const ATTR_INT: u64 = 2;

/// A float32 tensor `ValueInfoProto` of shape `[batch, width]`.
fn value_info(name: &str, width: usize) -> Msg {
    let mut batch = Msg::default();
    batch.string(2, "batch"); // TensorShapeProto.Dimension.dim_param
    let mut w = Msg::default();
    w.varint(1, width as u64); // TensorShapeProto.Dimension.dim_value
    let mut shape = Msg::default();
    shape.msg(1, batch); // TensorShapeProto.dim
    shape.msg(1, w);
    let mut tensor = Msg::default();
    tensor.varint(1, TENSOR_FLOAT); // TypeProto.Tensor.elem_type
    tensor.msg(2, shape); // TypeProto.Tensor.shape
    let mut ty = Msg::default();
    ty.msg(1, tensor); // TypeProto.tensor_type
    let mut v = Msg::default();
    v.string(1, name); // ValueInfoProto.name
    v.msg(2, ty); // ValueInfoProto.type
    v
}

/// A protobuf message being encoded: its fields' bytes, in order.
/// Repeated scalars are written unpacked (one key per value), which every
/// parser accepts for proto2 files such as onnx.proto.
#[derive(Default)]
struct Msg(Vec<u8>);

/// Wire types.
const VARINT: u32 = 0;
const LEN: u32 = 2;
const I32: u32 = 5;

/// Base-128 varint, least significant group first, high bit = more.
fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

impl Msg {
    fn key(&mut self, field: u32, wire: u32) {
        put_varint(&mut self.0, (u64::from(field) << 3) | u64::from(wire));
    }

    /// An integer field (int32/int64/enum: negatives as 64-bit two's
    /// complement, as protobuf does).
    fn varint(&mut self, field: u32, v: u64) {
        self.key(field, VARINT);
        put_varint(&mut self.0, v);
    }

    /// A `float` field (its bits, little-endian).
    fn fixed32(&mut self, field: u32, bits: u32) {
        self.key(field, I32);
        self.0.extend_from_slice(&bits.to_le_bytes());
    }

    /// A length-delimited field: bytes.
    fn bytes(&mut self, field: u32, b: &[u8]) {
        self.key(field, LEN);
        put_varint(&mut self.0, b.len() as u64);
        self.0.extend_from_slice(b);
    }

    /// A `string` field (UTF-8).
    fn string(&mut self, field: u32, s: &str) {
        self.bytes(field, s.as_bytes());
    }

    /// An embedded message.
    fn msg(&mut self, field: u32, m: Msg) {
        self.bytes(field, &m.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn varint(v: u64) -> Vec<u8> {
        let mut out = Vec::new();
        put_varint(&mut out, v);
        out
    }

    #[test]
    fn varints_encode_as_the_protobuf_documentation_shows() {
        assert_eq!(varint(0), [0x00]);
        assert_eq!(varint(1), [0x01]);
        assert_eq!(varint(127), [0x7f]);
        assert_eq!(varint(128), [0x80, 0x01]);
        assert_eq!(varint(150), [0x96, 0x01]); // the docs' example
        assert_eq!(varint(300), [0xac, 0x02]);
        assert_eq!(varint(16_384), [0x80, 0x80, 0x01]);
        // −1 as int64: ten bytes, the last holding the top bit.
        let mut minus_one = vec![0xff; 9];
        minus_one.push(0x01);
        assert_eq!(varint(-1i64 as u64), minus_one);
        assert_eq!(varint(u64::MAX).len(), 10);
    }

    #[test]
    fn fields_carry_their_number_and_wire_type() {
        let mut m = Msg::default();
        m.varint(1, 150);
        assert_eq!(m.0, [0x08, 0x96, 0x01]);
        let mut m = Msg::default();
        m.string(2, "testing"); // the docs' example
        assert_eq!(m.0, [0x12, 0x07, b't', b'e', b's', b't', b'i', b'n', b'g']);
        let mut m = Msg::default();
        m.fixed32(2, 1.0f32.to_bits());
        assert_eq!(m.0, [0x15, 0x00, 0x00, 0x80, 0x3f]);
        // Field 20 needs a two-byte key: (20 << 3) | 0 = 160.
        let mut m = Msg::default();
        m.varint(20, 2);
        assert_eq!(m.0, [0xa0, 0x01, 0x02]);
    }

    #[test]
    fn embedded_messages_are_length_prefixed() {
        let mut inner = Msg::default();
        inner.varint(1, 150);
        let mut outer = Msg::default();
        outer.msg(3, inner);
        assert_eq!(outer.0, [0x1a, 0x03, 0x08, 0x96, 0x01]);
    }

    #[test]
    fn initializers_hold_little_endian_float32() {
        let mut g = Graph::default();
        g.init("x", &[2], &[1.0, -2.0]);
        let t = &g.inits[0].0;
        // dims 2, data_type FLOAT, name "x", raw_data 8 bytes.
        let mut want = vec![0x08, 0x02, 0x10, 0x01, 0x42, 0x01, b'x', 0x4a, 0x08];
        want.extend_from_slice(&1.0f32.to_le_bytes());
        want.extend_from_slice(&(-2.0f32).to_le_bytes());
        assert_eq!(t, &want);
    }
}
