# Built-in presets are data: arch/presets/*.toml, embedded into the binary at configure time (a change to a
# preset re-runs the configure step).
file(GLOB TESSERA_PRESETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/presets/*.toml)
list(SORT TESSERA_PRESETS)
set(_embedded "// Generated from arch/presets/*.toml by arch/CMakeLists.txt; do not edit.\n#include \"arch/presets_embedded.h\"\nnamespace tessera {\nconst EmbeddedPreset kEmbeddedPresets[] = {\n")
foreach(preset ${TESSERA_PRESETS})
  get_filename_component(preset_name ${preset} NAME_WE)
  file(READ ${preset} preset_text)
  string(APPEND _embedded "  {\"${preset_name}\", R\"TESSERA_TOML(${preset_text})TESSERA_TOML\"},\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${preset})
endforeach()
string(APPEND _embedded "};\nconst size_t kEmbeddedPresetCount = sizeof(kEmbeddedPresets) / sizeof(kEmbeddedPresets[0]);\n}  // namespace tessera\n")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/presets_embedded.cpp.new "${_embedded}")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/presets_embedded.cpp.new ${CMAKE_CURRENT_BINARY_DIR}/presets_embedded.cpp COPYONLY)

file(GLOB TESSERA_ARCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(tessera_arch STATIC ${TESSERA_ARCH_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/presets_embedded.cpp)
target_link_libraries(tessera_arch PUBLIC tessera_sim nlohmann_json::nlohmann_json PRIVATE tessera_warnings tomlplusplus::tomlplusplus)
# The sampled fidelity's estimator (analysis/sampling.h).
target_link_libraries(tessera_arch PRIVATE tessera_analysis)
