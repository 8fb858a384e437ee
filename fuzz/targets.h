// The fuzz targets, one per parser of untrusted input: each takes arbitrary bytes and must either parse
// them or throw InputError (bad input, exit 2). Anything else (a crash, a sanitizer report, another
// exception) is a finding. Built into libFuzzer executables by clang (fuzz/CMakeLists.txt, TESSERA_FUZZ)
// and replayed over the seed corpora by tests/test_fuzz_corpus.cpp under any compiler.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tessera::fuzz {

// Returns true when the input parsed, false when it was refused as bad input.
bool gltf(const uint8_t* data, size_t size);   // load_gltf on a .gltf or (with the glTF magic) .glb
bool arch_toml(const uint8_t* data, size_t size);  // load_arch_text: a user's architecture file
bool media_toml(const uint8_t* data, size_t size);  // parse_media_text: a --media file
bool cube_lut(const uint8_t* data, size_t size);    // parse_cube_lut: a grade.lut .cube file
bool trace(const uint8_t* data, size_t size);       // TraceReader + validate(load_blobs): a .tstrace
// EventReader + frame stats + replay into a fresh Device: a .tsev (`tessera recost`). Input that does not
// start with the .tsev magic is the "split form" (tsev_from_split) and gets a valid container around it,
// so mutations reach the decoders behind the checksums and the deflate stream.
bool tsev(const uint8_t* data, size_t size);
// Split form: u32 LE meta bytes M, u32 LE resources bytes R, then M bytes of meta JSON, R bytes of the
// resources section, and the rest the raw (inflated) event stream; returns the .tsev file with correct
// checksums. Short input gives empty sections.
std::vector<uint8_t> tsev_from_split(const uint8_t* data, size_t size);

struct Target {
  const char* name;  // also the corpus folder: fuzz/corpus/<name>/
  bool (*run)(const uint8_t*, size_t);
};
const std::vector<Target>& targets();

}  // namespace tessera::fuzz
