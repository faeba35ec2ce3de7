# base/: the floor every other folder stands on (and that includes nothing above it): the
# frame model, little-endian byte order, the monotonic clock, error text, the block-id hash
# and atomic file replacement.
add_library(fcc_base STATIC frame.c err.c atomic_file.c)
