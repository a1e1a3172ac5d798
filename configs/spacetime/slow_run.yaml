# The run a quarter slower: every phase lasts 1.25 times as long. Flights under the
# same gravity must then rise higher, so the push-offs get stronger.
#   mocapcli spacetime-edit data-samples/run.bvh --edit configs/spacetime/slow_run.yaml -o slow.bvh
time_scale: 1.25
