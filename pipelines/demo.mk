# The demo pipeline: stages chained by their artifacts (Make re-runs only what changed).
OUTDIR ?= build/demo
MRICATH := $(BIN)/mricath

demo: setup $(OUTDIR)/shapes_3r.h5
	@echo "demo artifacts in $(OUTDIR)/"

$(OUTDIR)/shapes_3r.h5: configs/simulate_demo.yaml configs/catheter.yaml configs/currents_demo.csv $(STAMP)
	@mkdir -p $(OUTDIR)
	$(MRICATH) simulate configs/simulate_demo.yaml -o $@

# --- calibrate (issue 6): PSO of the PRB parameters against the rod under Table I ---
CALIB_DEPS := configs/catheter.yaml configs/loads/table1.yaml configs/prb_3r_star_paper.yaml $(STAMP)
.PHONY: calibration
calibration: $(OUTDIR)/params_3r.h5 $(OUTDIR)/params_6r.h5 $(OUTDIR)/params_9r.h5

$(OUTDIR)/params_%.h5: configs/calibrate_%.yaml $(CALIB_DEPS)
	@mkdir -p $(OUTDIR)
	$(MRICATH) calibrate $< -o $@

# --- reconstruct (issue 4): rig calibration + 3D shapes from the sample experiment's images ---
RECON_DEPS := configs/reconstruct.yaml configs/catheter.yaml sample_data/currents.csv sample_data/truth.h5 \
	$(wildcard sample_data/frames/*.png) $(wildcard sample_data/calib/*.png) $(STAMP)
.PHONY: reconstruct
reconstruct: $(OUTDIR)/shapes_measured.h5

$(OUTDIR)/shapes_measured.h5: $(RECON_DEPS)
	@mkdir -p $(OUTDIR)
	$(MRICATH) reconstruct configs/reconstruct.yaml -o $@ --rig-out $(OUTDIR)/rig.h5

$(OUTDIR)/rig.h5: $(OUTDIR)/shapes_measured.h5
