# excaval: build the binary, ship it with ONNX Runtime from the PyPI wheel.
FROM rust:1.95-bookworm AS build
WORKDIR /src
RUN apt-get update && apt-get install -y --no-install-recommends python3-pip nodejs npm && rm -rf /var/lib/apt/lists/*
COPY . .
RUN make setup PYTHON=python3 && cargo build --release --locked

FROM debian:bookworm-slim
RUN useradd --system --home /app excaval
WORKDIR /app
COPY --from=build /src/target/release/excaval /app/bin/excaval
COPY --from=build /src/.ort/lib/libonnxruntime.so /app/.ort/lib/libonnxruntime.so
COPY --from=build /src/static /app/static
COPY --from=build /src/node_modules/three /app/node_modules/three
# The learned scorer's models (ONNX and manifest; the server checks them at start).
COPY --from=build /src/models/manifest.json /src/models/dynamics_encoder.onnx /src/models/dynamics_decoder.onnx /src/models/safety_encoder.onnx /app/models/
# The trained policies the HUD offers to watch (`serve --policies`, default models/policies).
COPY --from=build /src/models/policies/dynamic-safety.json /app/models/policies/
RUN mkdir -p /app/data && chown excaval /app/data
USER excaval
EXPOSE 8080
# The binary finds .ort/lib/ one folder above itself. Session ticks run at
# niceness -10 only with CAP_SYS_NICE (`docker run --cap-add SYS_NICE ...`);
# without it they stay at 0 and only the I/O threads are niced (+10).
ENTRYPOINT ["/app/bin/excaval"]
CMD ["serve", "--addr", "0.0.0.0:8080", "--db", "/app/data/excaval.db"]
