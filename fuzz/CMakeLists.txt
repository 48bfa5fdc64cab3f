# libFuzzer harnesses (Debian's clang with libclang-rt-dev): `cmake --preset fuzz`, or scripts/fuzz.sh, which builds
# them and runs each on its committed seed corpus (fuzz/corpus/<harness>/). docs/safety.md has the campaign.
set(SOFTANKLE_FUZZ_HARNESSES frame_decoder robot_yaml truth_yaml subjects_yaml controller_yaml scenario_yaml
    trajectory_csv protocol_yaml patient_json study_yaml overrides uncertainty_yaml)
foreach(h IN LISTS SOFTANKLE_FUZZ_HARNESSES)
  add_executable(fuzz_${h} fuzz_${h}.cpp)
  target_link_libraries(fuzz_${h} PRIVATE softankle)
  target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
endforeach()
# the frame decoder's seed corpus, made by the encoder (a plain program)
add_executable(make_frame_corpus make_frame_corpus.cpp)
target_link_libraries(make_frame_corpus PRIVATE softankle)
