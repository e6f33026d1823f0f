# --- sample data (issue 4) ------------------------------------------------------------------
# `make sample-data` regenerates sample_data/ (frames, board images, truth.h5; currents.csv is
# its input) from configs/synth.yaml. Seeds are fixed and SOURCE_DATE_EPOCH pins the artifact
# timestamp, so the files come out byte-identical.
SAMPLE_DATA ?= sample_data
SAMPLE_DATA_EPOCH ?= 1735689600

sample-data: setup
	SOURCE_DATE_EPOCH=$(SAMPLE_DATA_EPOCH) $(BIN)/mricath synth configs/synth.yaml -o $(SAMPLE_DATA)
