"""excaval's training pipeline: two VAEs learned from expert sessions
(a dynamics VAE over windows of engine metrics, a safety VAE over
infractions), exported to ONNX for the Rust scorer.

The jobs, in order (``pipeline.run`` chains them): ``data.load``,
``train.train``, ``calibrate.calibrate``, ``evaluate.evaluate``,
``export.export``. The feature code in ``data`` mirrors
``src/score/features.rs`` exactly; the Rust parity test checks the exported
models against the golden vectors ``export`` writes.
"""
