# libFuzzer targets (clang only): every parser of bytes from outside. Built by the `fuzz` preset and
# run by tools/run_tests.sh for a bounded time each.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "IOCT_BUILD_FUZZERS needs clang (the fuzz preset uses clang++-14); got ${CMAKE_CXX_COMPILER_ID}")
endif()

function(ioct_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  ioct_warnings(${name})
endfunction()

ioct_fuzzer(ioct-fuzz-motion-frames motion_frames_fuzzer.cc ioct_proto)   # host -> controller bytes
ioct_fuzzer(ioct-fuzz-bscan-frames bscan_frames_fuzzer.cc ioct_proto)     # microscope -> host bytes
ioct_fuzzer(ioct-fuzz-udp-can-frames udp_can_frames_fuzzer.cc ioct_hal)   # simulated CAN datagrams
ioct_fuzzer(ioct-fuzz-nrrd nrrd_fuzzer.cc ioct_host_io)                    # volume files: NRRD (+ gzip)
ioct_fuzzer(ioct-fuzz-npz npz_fuzzer.cc ioct_host_io)                      # .npz / .npy
ioct_fuzzer(ioct-fuzz-heidelberg-vol heidelberg_vol_fuzzer.cc ioct_host_io)  # Heidelberg .vol
ioct_fuzzer(ioct-fuzz-bscan-assembler bscan_assembler_fuzzer.cc ioct_host_io)  # BScanAssembler::Add
ioct_fuzzer(ioct-fuzz-canopen-frames canopen_frames_fuzzer.cc ioct_drive_sim_lib)  # CAN bus: drive model, EMCY, simulator
ioct_fuzzer(ioct-fuzz-controller-config controller_config_fuzzer.cc ioct_firmware)  # the controller's JSON config
ioct_fuzzer(ioct-fuzz-modbus-replies modbus_replies_fuzzer.cc ioct_firmware)  # safety I/O module replies
# The JSON inputs of the simulator and the console: their parsers' sources compiled in, so that the
# fuzz build needs neither the renderer nor the host's vision and DNN code.
ioct_fuzzer(ioct-fuzz-scene-json scene_json_fuzzer.cc ioct_host_io nlohmann_json::nlohmann_json)
target_sources(ioct-fuzz-scene-json PRIVATE ${PROJECT_SOURCE_DIR}/tools/sim/src/scene_json.cc
                                            ${PROJECT_SOURCE_DIR}/tools/sim/src/scene_parameters.cc)
target_include_directories(ioct-fuzz-scene-json PRIVATE ${PROJECT_SOURCE_DIR}/tools/sim/include)
ioct_fuzzer(ioct-fuzz-operator-script operator_script_fuzzer.cc ioct_host_io nlohmann_json::nlohmann_json)
target_sources(ioct-fuzz-operator-script PRIVATE ${PROJECT_SOURCE_DIR}/host/src/operator_script.cc
                                                 ${PROJECT_SOURCE_DIR}/host/src/layer_profile.cc
                                                 ${PROJECT_SOURCE_DIR}/host/src/refraction.cc)
ioct_fuzzer(ioct-fuzz-needle-mount needle_mount_fuzzer.cc Eigen3::Eigen nlohmann_json::nlohmann_json)
target_sources(ioct-fuzz-needle-mount PRIVATE ${PROJECT_SOURCE_DIR}/tools/sim/src/needle_mount.cc)
target_include_directories(ioct-fuzz-needle-mount PRIVATE ${PROJECT_SOURCE_DIR}/tools/sim/include)
# ioct-hostd's config (host/service/hostd_config.cc, its source compiled in: the parsing only; building
# the networks and the navigation from it is hostd_config_components.cc, not compiled here).
ioct_fuzzer(ioct-fuzz-hostd-config hostd_config_fuzzer.cc ioct_host_io nlohmann_json::nlohmann_json)
target_sources(ioct-fuzz-hostd-config PRIVATE ${PROJECT_SOURCE_DIR}/host/service/hostd_config.cc)
target_compile_definitions(ioct-fuzz-hostd-config PRIVATE IOCT_HOST_MODELS_DIR="${PROJECT_SOURCE_DIR}/host/models")
# The segmentation models' sidecar JSON (LoadSegmenterModelInfo in host/src/segmenter_model.cc, compiled
# in; its preprocessing needs OpenCV's imgproc).
ioct_fuzzer(ioct-fuzz-segmenter-model segmenter_model_fuzzer.cc ioct_host_io nlohmann_json::nlohmann_json opencv_imgproc)
target_sources(ioct-fuzz-segmenter-model PRIVATE ${PROJECT_SOURCE_DIR}/host/src/segmenter_model.cc)
