#!/usr/bin/env bash
# run.sh BUILD_DIR SOURCE_DIR [PYTHON PYTHON_INSTALL_DIR]: installs the build into a fresh prefix,
# builds the consumer against it with find_package(voxlens) and runs it, then runs the installed
# CLI and, when the build has the Python module, imports the installed package and checks that
# its frame is the installed CLI's PNG, with every library loaded from the prefix.
set -euo pipefail
build=$1 source=$2 python=${3:-} python_dir=${4:-}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
cmake -S "$source/tests/install/consumer" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" > "$work/configure.log" \
  || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/consumer" > "$work/build.log" || { cat "$work/build.log"; exit 1; }
"$work/consumer/consumer" "$work"

unset LD_LIBRARY_PATH PYTHONPATH
"$prefix/bin/voxlens" synth baggage --size 128 -o "$work/bag.vdb" > /dev/null
"$prefix/bin/voxlens" render "$work/bag.vdb" --size 48x32 -o "$work/cli.png"
[ -z "$python" ] && exit 0
PYTHONPATH="$prefix/$python_dir" PREFIX="$prefix" WORK="$work" "$python" - <<'PY'
import os, voxlens
prefix, work = os.environ["PREFIX"], os.environ["WORK"]
assert voxlens.__file__.startswith(prefix), voxlens.__file__
image = voxlens.open(os.path.join(work, "bag.vdb")).render(size=(48, 32))
assert voxlens.encode_png(image) == open(os.path.join(work, "cli.png"), "rb").read(), "the installed module's frame is not the CLI's"
loaded = {line.split()[-1] for line in open("/proc/self/maps") if "libvoxlens" in line}
assert loaded and all(path.startswith(prefix) for path in loaded), loaded
print("installed module:", voxlens.__file__, "libraries:", sorted(os.path.basename(p) for p in loaded))
PY
