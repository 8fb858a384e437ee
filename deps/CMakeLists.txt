# Third-party code compiled into Tessera from Debian's headers, in place of its shared libraries: each
# shared library costs every tessera process its mapping, relocations and symbol lookups at start-up
# (docs/fidelity.md, "Process start-up"). Position-independent, so the capture layer can link them too.
add_library(tessera_tinygltf STATIC tinygltf_impl.cpp)
target_include_directories(tessera_tinygltf SYSTEM PUBLIC ${STB_INCLUDE_DIR})
target_link_libraries(tessera_tinygltf PUBLIC nlohmann_json::nlohmann_json stb::stb)
add_library(tessera_toml STATIC toml_impl.cpp)
target_compile_definitions(tessera_toml PUBLIC TOML_HEADER_ONLY=0)
target_compile_features(tessera_toml PUBLIC cxx_std_17)
set_target_properties(tessera_tinygltf tessera_toml PROPERTIES POSITION_INDEPENDENT_CODE ON)
