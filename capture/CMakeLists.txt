# VK_LAYER_TESSERA_capture: a Vulkan layer (a shared library and its JSON manifest, both in
# build/capture/) that records an application's frames into a .tstrace. Needs the Vulkan headers
# (libvulkan-dev); without them it is not built and the capture tests skip.
find_package(Vulkan QUIET)
if(NOT Vulkan_FOUND)
  message(STATUS "Tessera: Vulkan headers not found; the capture layer is not built")
  return()
endif()

# The layer lives inside other programs: it carries its own position-independent copy of the trace
# writer and the device types it encodes, with every symbol but the loader's entry points hidden.
file(GLOB _tessera_capture_sim CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/sim/*.cpp)
add_library(tessera_capture_core STATIC ${_tessera_capture_sim} ${CMAKE_SOURCE_DIR}/traces/trace.cpp ${CMAKE_SOURCE_DIR}/traces/codec.cpp)
set_target_properties(tessera_capture_core PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(tessera_capture_core PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(tessera_capture_core PUBLIC GLM_ENABLE_EXPERIMENTAL)
target_link_libraries(tessera_capture_core PUBLIC glm::glm TBB::tbb nlohmann_json::nlohmann_json
                      PRIVATE tessera_warnings TinyGLTF::TinyGLTF stb::stb ZLIB::ZLIB)

add_library(VkLayer_tessera_capture SHARED layer.cpp translate.cpp)
set_target_properties(VkLayer_tessera_capture PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(VkLayer_tessera_capture PRIVATE tessera_capture_core Vulkan::Headers tessera_warnings)
# Vulkan structs are initialised as {sType} with the rest zero, which is what the warning flags.
target_compile_options(VkLayer_tessera_capture PRIVATE -Wno-missing-field-initializers)
target_link_options(VkLayer_tessera_capture PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)
configure_file(VkLayer_tessera_capture.json.in ${CMAKE_CURRENT_BINARY_DIR}/VkLayer_tessera_capture.json @ONLY)
