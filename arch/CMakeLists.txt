file(GLOB TESSERA_ARCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(tessera_arch STATIC ${TESSERA_ARCH_SOURCES})
target_link_libraries(tessera_arch PUBLIC tessera_sim nlohmann_json::nlohmann_json PRIVATE tessera_warnings tomlplusplus::tomlplusplus)
