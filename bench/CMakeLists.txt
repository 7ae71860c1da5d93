# Google Benchmark programs: bench/<name>_bench.cpp -> bench_<name>. Run by hand, never in CI;
# results go to docs/benchmarks.md.
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${benches})
  get_filename_component(stem ${src} NAME_WE)
  string(REPLACE "_bench" "" name ${stem})
  add_executable(bench_${name} ${src})
  target_link_libraries(bench_${name} PRIVATE flashmat_core benchmark::benchmark flashmat_warnings)
  flashmat_use_torch_pch(bench_${name})
endforeach()
