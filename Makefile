# excaval — two commands on a fresh machine:
#   make serve   install what is missing, build, run the main job
#   make test    install what is missing, run every check and test
#
# ONNX Runtime is not downloaded by `ort` (no network but the registries): it
# comes from the `onnxruntime` wheel on PyPI, unpacked into .ort/lib/.

ORT_VERSION := 1.31.1
ORT_DIR     := .ort
ORT_LIB     := $(ORT_DIR)/lib/libonnxruntime.so
PYTHON      ?= python3
CARGO       ?= cargo

.PHONY: all setup serve simulate test lint fmt bench clean

all: test

setup: $(ORT_LIB)

$(ORT_LIB):
	@mkdir -p $(ORT_DIR)/wheel $(ORT_DIR)/lib
	$(PYTHON) -m pip download --quiet --no-deps --only-binary=:all: \
		-d $(ORT_DIR)/wheel "onnxruntime==$(ORT_VERSION)"
	$(PYTHON) -c "import glob, zipfile, shutil; \
		w = glob.glob('$(ORT_DIR)/wheel/onnxruntime-$(ORT_VERSION)-*.whl')[0]; \
		z = zipfile.ZipFile(w); \
		n = [m for m in z.namelist() if m.startswith('onnxruntime/capi/libonnxruntime.so.')][0]; \
		shutil.copyfileobj(z.open(n), open('$(ORT_LIB).tmp', 'wb'))"
	mv $(ORT_LIB).tmp $(ORT_LIB)
	@echo "ONNX Runtime $(ORT_VERSION) installed at $(ORT_LIB)"

# Until the server lands, the main job is one headless scripted session.
serve: setup
	$(CARGO) run --release -- simulate --operator smooth --seed 1

simulate: serve

fmt:
	$(CARGO) fmt --all -- --check

lint:
	$(CARGO) clippy --all-targets -- -D warnings

test: setup fmt lint
	$(CARGO) test --all-targets

bench: setup
	$(CARGO) bench --bench sim_step

clean:
	$(CARGO) clean
	rm -rf $(ORT_DIR)
