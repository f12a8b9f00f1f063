"""excaval's training pipeline: two VAEs learned from expert sessions
(a dynamics VAE over windows of engine metrics, a safety VAE over
infractions), exported to ONNX for the Rust scorer.

The feature code here mirrors ``src/score/features.rs`` exactly; the Rust
parity test checks the exported models against golden vectors written by
``export.py``.
"""
