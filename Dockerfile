# excaval: build the binary, ship it with ONNX Runtime from the PyPI wheel.
FROM rust:1.95-bookworm AS build
WORKDIR /src
RUN apt-get update && apt-get install -y --no-install-recommends python3-pip && rm -rf /var/lib/apt/lists/*
COPY . .
RUN make setup PYTHON=python3 && cargo build --release --locked

FROM debian:bookworm-slim
RUN useradd --system --home /app excaval
WORKDIR /app
COPY --from=build /src/target/release/excaval /app/bin/excaval
COPY --from=build /src/.ort/lib/libonnxruntime.so /app/.ort/lib/libonnxruntime.so
COPY --from=build /src/static /app/static
COPY --from=build /src/models /app/models
USER excaval
# The binary finds .ort/lib/ one folder above itself.
ENTRYPOINT ["/app/bin/excaval"]
CMD ["simulate", "--operator", "smooth", "--seed", "1"]
