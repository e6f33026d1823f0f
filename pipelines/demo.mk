# The demo pipeline: stages chained by their artifacts (Make re-runs only what changed).
OUTDIR ?= build/demo
MRICATH := $(BIN)/mricath

demo: setup $(OUTDIR)/shapes_3r.h5
	@echo "demo artifacts in $(OUTDIR)/"

$(OUTDIR)/shapes_3r.h5: configs/simulate_demo.yaml configs/catheter.yaml configs/currents_demo.csv $(STAMP)
	@mkdir -p $(OUTDIR)
	$(MRICATH) simulate configs/simulate_demo.yaml -o $@
