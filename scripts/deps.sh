# Sourced by scripts/demo and scripts/test: installs the Debian packages dinemo needs, only those
# that are missing, with one `apt-get update` at most. Debian 12 (bookworm) package names.

# Build and library dependencies (the demo needs these).
DINEMO_BUILD_PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libopenblas-serial-dev libceres-dev libglm-dev libtinygltf-dev nlohmann-json3-dev libstb-dev
  libtinyobjloader-dev libcli11-dev libzip-dev libmatio-dev zlib1g-dev libssl-dev
  gnuplot-nox
)
# Test-only dependencies: test framework, benchmark, reference renderer, oracles, the Python package.
DINEMO_TEST_PACKAGES=(
  catch2 libbenchmark-dev libosmesa6-dev libopencv-dev doxygen
  python3-numpy python3-scipy python3-torch python3-onnx
  pybind11-dev python3-pybind11 python3-pytest
)
# The fuzz targets (tests/fuzz, -DDINEMO_BUILD_FUZZERS=ON): clang with libFuzzer; not needed by
# the demo or scripts/test. Install with: source scripts/deps.sh && dinemo_install_packages "${DINEMO_FUZZ_PACKAGES[@]}"
DINEMO_FUZZ_PACKAGES=(clang-14)
# Node.js and npm fetch the pretrained backbone (scripts/fetch_models, for the demo too) and run
# the test oracles (glTF validator, onnxruntime, TensorFlow.js). Machines that ship their own Node
# (not from Debian's package) keep it; otherwise Debian's nodejs and npm are installed.
if ! command -v node > /dev/null 2>&1 || ! command -v npm > /dev/null 2>&1; then
  DINEMO_BUILD_PACKAGES+=(nodejs npm)
  DINEMO_TEST_PACKAGES+=(nodejs npm)
fi

dinemo_missing_packages() {
  local p missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  echo "${missing[@]}"
}

dinemo_install_packages() {
  local missing
  missing=$(dinemo_missing_packages "$@")
  if [ -z "$missing" ]; then
    echo "dinemo: all required Debian packages are installed"
    return 0
  fi
  echo "dinemo: installing missing packages: $missing"
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  # shellcheck disable=SC2086
  $sudo apt-get install -y -qq --no-install-recommends $missing
}
