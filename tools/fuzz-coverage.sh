#!/usr/bin/env bash
# fuzz-coverage.sh [READER...]: line coverage of each reader (or those named) by its fuzz corpus
# (llvm-cov). Builds the fuzz targets with clang's source-based coverage in build-cov, runs each target once over the corpus
# the fuzz label left in build-fuzz (run `ctest --test-dir build-fuzz -L fuzz` first) and its
# seeds, and prints the lines covered in the reader's own source files.
set -euo pipefail
cd "$(dirname "$0")/.."
CC=clang CXX=clang++ cmake -S . -B build-cov -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXLENS_FUZZ=ON \
  -DVOXLENS_BUILD_BENCH=OFF -DCMAKE_CXX_FLAGS="-fprofile-instr-generate -fcoverage-mapping" > /dev/null
readers=("$@")
[ ${#readers[@]} -gt 0 ] || readers=(dicom dicom-series vdb metaimage nrrd nifti vtk-image vti slc vtk-polylines trackvis tck trx
                                     csv-trajectories json-trajectories transfer-function camera)
cmake --build build-cov -j2 --target "${readers[@]/#/fuzz-}" > /dev/null
profiles=build-cov/prof
rm -rf "$profiles" && mkdir -p "$profiles"
objects=()
for library in build-cov/sparse/libvoxlens_sparse.so build-cov/ingest/libvoxlens_ingest.so build-cov/render/libvoxlens_render.so; do
  objects+=(-object "$library")
done
# reader: the source files that are its own
declare -A sources=(
  [dicom]="ingest/src/Dicom.cpp ingest/src/DicomLayout.cpp ingest/src/JpegHeader.cpp ingest/src/DicomStack.cpp"
  [dicom-series]="ingest/src/Dicom.cpp ingest/src/DicomLayout.cpp ingest/src/DicomStack.cpp"
  [vdb]="sparse/src/Volume.cpp sparse/src/VdbLayout.cpp"
  [metaimage]="ingest/src/MetaImage.cpp"
  [nrrd]="ingest/src/Nrrd.cpp"
  [nifti]="ingest/src/Nifti.cpp"
  [vtk-image]="ingest/src/VtkImage.cpp ingest/src/VtkLegacyLayout.cpp"
  [vti]="ingest/src/VtkImage.cpp"
  [slc]="ingest/src/SlcLayout.cpp"
  [vtk-polylines]="ingest/src/Polylines.cpp ingest/src/Streamlines.cpp"
  [trackvis]="ingest/src/Polylines.cpp"
  [tck]="ingest/src/Polylines.cpp"
  [trx]="ingest/src/Trx.cpp"
  [csv-trajectories]="ingest/src/Trajectories.cpp"
  [json-trajectories]="ingest/src/Trajectories.cpp"
  [transfer-function]="render/src/TransferFunction.cpp"
  [camera]="render/src/Camera.cpp"
)
printf "%-18s %-32s %8s %8s %8s\n" reader file lines missed covered
for reader in "${readers[@]}"; do
  corpus=build-fuzz/tests/fuzz/corpus/$reader
  [ -d "$corpus" ] || { echo "$reader: no corpus in $corpus (run the fuzz label first)"; continue; }
  # Leaks do not count here (the fuzz label checks them): a leak report would end the run before
  # its profile is written (GDCM's known leaks did, leaving DICOM at 0%).
  ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 LLVM_PROFILE_FILE="$profiles/$reader-%p.profraw" \
    build-cov/tests/fuzz/fuzz-$reader -runs=0 -timeout=10 -artifact_prefix="$profiles/" "$corpus" tests/fuzz/seeds > /dev/null 2>&1 || true
  llvm-profdata-14 merge -sparse "$profiles/$reader"-*.profraw -o "$profiles/$reader.profdata"
  for file in ${sources[$reader]}; do
    llvm-cov-14 report "build-cov/tests/fuzz/fuzz-$reader" "${objects[@]}" -instr-profile="$profiles/$reader.profdata" "$PWD/$file" 2>/dev/null |
      awk -v reader="$reader" -v file="$file" '$1 ~ /\.cpp$/ { printf "%-18s %-32s %8s %8s %8s\n", reader, file, $8, $9, $10 }'
  done
done
