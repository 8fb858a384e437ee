// What the fuzz targets share: a private scratch folder per process and bytes as text.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace tessera::fuzz {
// A private folder per process for inputs that are read from a file (glTF, .tsev); nothing else in it, so
// a relative URI in the input finds nothing.
const std::string& scratch_dir();
inline std::string text_of(const uint8_t* data, size_t size) { return std::string(reinterpret_cast<const char*>(data), size); }
// With TESSERA_FUZZ_PRINT set, prints why an input was refused (for naming and checking corpora).
void note_refusal(const char* what);
// Writes the bytes to scratch_dir()/name and returns the path.
std::string write_scratch(const std::string& name, const uint8_t* data, size_t size);
}  // namespace tessera::fuzz
