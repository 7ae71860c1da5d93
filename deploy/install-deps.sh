#!/usr/bin/env bash
# Installs every Debian 12 package flashmat needs to build, test and run.
# Idempotent: packages already present are left alone. Needs root (or sudo).
set -euo pipefail

PACKAGES=(
  build-essential g++ cmake pkg-config ninja-build git
  libtorch-dev            # LibTorch (CPU): network, renderer, training
  libcpp-httplib-dev      # HTTP server and client (compiled library, found via pkg-config)
  libssl-dev libbrotli-dev  # headers httplib.h includes (its pkg-config Cflags enable TLS,
                            # brotli); OpenSSL also gives the service SHA-256 and tokens
  nlohmann-json3-dev      # JSON for the API contract and weights metadata
  libopencv-dev           # image decode/encode, resizing
  libsqlite3-dev          # capture store (the embedded default)
  libpq-dev               # the PostgreSQL store (several servers, one database)
  postgresql              # the PostgreSQL store's tests start a throwaway cluster of their own
  libgtest-dev libgmock-dev  # tests
  libbenchmark-dev        # benchmarks
  libexif-dev             # EXIF orientation and focal length
  libjpeg-dev             # JPEG decoding (libjpeg-turbo): refuses scans shorter than the frame
  libpng-dev              # PNG decoding with libpng's warnings kept out of the JSON log
  libheif-dev             # HEIC/HEIF decoding (the iPhone's default format)
  libopenblas0-openmp     # fast BLAS (the default libblas.so.3 is the slow reference one)
  zlib1g-dev              # maps.zip
  curl                    # used by the README's main command and the deploy tests
  nginx openssl           # tests/service/nginx_test.cpp serves deploy/nginx/flashmat.conf
  clang libclang-rt-14-dev  # libFuzzer targets with ASan/UBSan (fuzz/run.sh)
  nodejs                  # the Khronos glTF validator (tools/gltf) for the export tests
  chromium fonts-dejavu-core  # the web app's tests in a real browser (tools/web, headless)
  libxml2-utils           # xmllint: the MaterialX export is well-formed XML (tests/export)
  blender python3-numpy   # Blender imports and renders the glb export (tests/service,
                          # tools/blender); its glTF importer needs NumPy
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  # The tests run their own nginx; the package's default site on port 80, which Debian starts
  # where systemd runs, is not wanted. Only when this script installed nginx.
  if [[ " ${missing[*]} " == *" nginx "* ]] && command -v systemctl > /dev/null &&
     systemctl is-enabled nginx > /dev/null 2>&1; then
    $SUDO systemctl disable --now nginx > /dev/null 2>&1 || true
    echo "install-deps: nginx installed for the tests; its system service is left disabled"
  fi
fi

# Point libblas.so.3 / liblapack.so.3 at OpenBLAS (OpenMP build) instead of the reference BLAS.
arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
for lib in libblas.so.3 liblapack.so.3; do
  cand="/usr/lib/$arch/openblas-openmp/$lib"
  if [ -e "$cand" ]; then
    $SUDO update-alternatives --set "$lib-$arch" "$cand" >/dev/null 2>&1 || true
  fi
done
# npm packages the tests use, pinned by the package-lock.json of tools/gltf, tools/openapi
# and tools/web.
# Debian's nodejs comes without npm (the npm package); NodeSource's bundles it, and conflicts
# with that package.
if ! command -v npm > /dev/null; then
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends npm
fi
root=$(cd "$(dirname "$0")/.." && pwd)
if [ ! -d "$root/tools/gltf/node_modules/gltf-validator" ]; then
  echo "install-deps: npm ci in tools/gltf (the glTF validator)"
  npm ci --prefix "$root/tools/gltf" --no-audit --no-fund --loglevel=error
fi
if [ ! -d "$root/tools/openapi/node_modules/@redocly/cli" ] ||
   [ ! -d "$root/tools/openapi/node_modules/@apidevtools/swagger-cli" ]; then
  echo "install-deps: npm ci in tools/openapi (Redocly CLI and swagger-cli, the API description's checkers)"
  npm ci --prefix "$root/tools/openapi" --no-audit --no-fund --loglevel=error
fi
if [ ! -d "$root/tools/web/node_modules/puppeteer-core" ]; then
  echo "install-deps: npm ci in tools/web (puppeteer-core, driving the system chromium)"
  npm ci --prefix "$root/tools/web" --no-audit --no-fund --loglevel=error
fi
echo "install-deps: all packages and npm tools present"
