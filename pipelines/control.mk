# make control-study: closed-loop tip control in simulation (issue 26), into build/control/:
#   control on the prototype (10 Hz, 100 ms, heartbeat, model mismatch), on make example's catheter and with the
#   dynamic 10R plant, and the force regulation at a wall (configs/control_contact.yaml)
#   → the gain × latency × model-error study of the prototype (map) → a report with both. About 2–3 min.
CT ?= build/control

.PHONY: control-study

control-study: setup
	@mkdir -p $(CT)
	$(MRICATH) control configs/control_prototype.yaml -o $(CT)/control.h5
	$(MRICATH) control configs/examples/control.yaml -o $(CT)/control_example.h5
	$(MRICATH) control configs/control_prototype_dynamic.yaml -o $(CT)/control_dynamic.h5
	$(MRICATH) control configs/control_contact.yaml -o $(CT)/control_contact.h5
	$(BIN)/python -m mricath_cli.studies.control_map configs/control_prototype.yaml -o $(CT)
	$(MRICATH) report configs/control_report.yaml -o $(CT)/report.md --set control=$(CT)/control.h5 \
	  --set control_study=$(CT)/control_study.csv
