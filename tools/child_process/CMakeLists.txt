# tools/child_process/: ChildProcess, a program started with its stdin on a pipe and its output in a log
# file, stopped with SIGTERM (then SIGKILL). Used by ioct-demo to run the simulators and the controller as
# separate processes, and by the multi-process tests.
ioct_library(ioct_child_process SOURCES src/child_process.cc)
