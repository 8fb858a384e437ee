add_executable(tessera tessera_main.cpp big_pages.cpp run_report.cpp cmd_arch.cpp cmd_trace.cpp cmd_post.cpp cmd_recost.cpp cmd_report.cpp cmd_sweep.cpp)
target_link_libraries(tessera PRIVATE tessera_traces tessera_workloads tessera_analysis tessera_arch tessera_sim CLI11::CLI11 nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus tessera_warnings)
# Captured Vulkan traces run their SPIR-V shaders through the interpreter when it is built.
if(TARGET tessera_spirv)
  target_link_libraries(tessera PRIVATE tessera_spirv)
  target_compile_definitions(tessera PRIVATE TESSERA_HAVE_SPIRV)
endif()
