# Google Benchmark programs, run by hand and never in CI; results go to docs/benchmarks.md.
# bench/<name>_bench.cpp -> bench_<name>, linked only against the modules it measures.
function(flashmat_add_bench name)
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/${name}_bench.cpp)
  if(NOT EXISTS ${src})
    return()
  endif()
  add_executable(bench_${name} ${src})
  target_link_libraries(bench_${name} PRIVATE ${ARGN} benchmark::benchmark flashmat_warnings)
  flashmat_use_torch_pch(bench_${name})
endfunction()

flashmat_add_bench(render flashmat::render)
flashmat_add_bench(synth flashmat::synth)
flashmat_add_bench(nn flashmat::core)
flashmat_add_bench(relief flashmat::export)
