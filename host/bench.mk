# host/bench.mk - benchmarks of the host tools (included by the top Makefile).
#
#   bench-host-logs   run log writer: sustained telemetry written with no loss, at and above the
#                     full telemetry rate (SITL at 1x, 2x and 3x) -> build/bench/host-logs.json

.PHONY: bench-host-logs
bench-host-logs: setup sitl-bin
	@mkdir -p $(BUILD)/bench
	$(PY) -m mecanum.run.bench --seconds 3 --speedups 1 2 3 --out $(BUILD)/bench/host-logs.json

BENCH_TARGETS += bench-host-logs
