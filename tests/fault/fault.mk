# tests/fault/fault.mk - the upload fault campaign (host/src/mecanum/sitl/faults.py).
#
#   fault-campaign   1,000 randomised upload sessions over a damaged link, seeded, between the
#                    host's upload session and the robot's (build/transport/gcc/mec_link_robot);
#                    every session verified correct or cleanly refused, else it fails;
#                    figures in build/bench/faults.json for `make bench`.
# `make test` runs a 100-session version (tests/fault/test_campaign.py) with the other fault
# tests in tests/fault/ (SITL with the link proxy and plant faults).

FAULT_SESSIONS ?= 1000
FAULT_SEED     ?= 1

.PHONY: fault-campaign
fault-campaign: setup proto-robot
	@mkdir -p $(BUILD)/bench
	$(PY) -m mecanum.sitl.faults --sessions $(FAULT_SESSIONS) --seed $(FAULT_SEED) --out $(BUILD)/bench/faults.json

BENCH_TARGETS += fault-campaign
