// The data elements of a DICOM file checked before GDCM reads it.
#pragma once

#include <filesystem>

namespace voxlens::ingest_internal {

/// @brief Every data element's declared length fits in the file: the meta group (explicit VR
/// little endian), then the data set in its transfer syntax (implicit or explicit VR, little or
/// big endian), sequences and items entered, fragments of encapsulated pixel data skipped.
/// GDCM allocates and zero-fills a declared length before it reads the value (up to 4 GiB for
/// one damaged field), and reads a file that ends inside its Pixel Data with the missing pixels
/// zero. An explicit VR that is not two capitals is refused too (zeros padding the file's end
/// excepted). Parts the walk cannot follow (a deflated data set, an undefined-length UN) are
/// left to GDCM.
/// @throw Error naming the file and the element at fault.
void checkDicomLengths(const std::filesystem::path& path);

/// The 128-byte preamble and "DICM" of a DICOM Part 10 file.
bool hasDicomPreamble(const std::filesystem::path& path);

}  // namespace voxlens::ingest_internal
