"""The trial harness: runs the service's nodes on the simulator and judges them by the world's
truth (benchmarks, experiments and tests only; the robot's runtime never imports it)."""
