// The data elements of a DICOM file checked before GDCM reads it.
#pragma once

#include <filesystem>

namespace voxlens::ingest_internal {

/// @brief Walks the meta group (explicit VR little endian), then the data set in its transfer
/// syntax (implicit or explicit VR, little or big endian, deflated: walked inflated, up to
/// 1 GiB), entering sequences and items and skipping the fragments of encapsulated pixel data.
/// Refused: a file that starts like neither (startsLikeDicom), a declared length past the end of the file (GDCM allocates and zero-fills it first,
/// up to 4 GiB, and reads a file that ends inside its Pixel Data with the missing pixels zero),
/// tags that do not ascend within a data set (GDCM's look-ups then assert), an explicit VR that
/// DICOM does not define (GDCM reads such an element's length otherwise), an undefined length
/// on anything but a sequence or OB/OW pixel data, and stray bytes after the last element (GDCM asserts on
/// these). An undefined-length UN is left to GDCM.
/// @throw Error naming the file and the element at fault.
void checkDicomLayout(const std::filesystem::path& path);

/// The 128-byte preamble and "DICM" of a DICOM Part 10 file, or an element of the meta group or
/// of group 0008 at the start of a file without them: what checkDicomLayout() walks.
bool startsLikeDicom(const std::filesystem::path& path);

}  // namespace voxlens::ingest_internal
