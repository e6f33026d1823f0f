# make contact: the catheter held against a wall at a target force (issue 12), into build/contact/:
#   actuate (3R inverted for 4 mN along a line on the wall; 3R* and the rod evaluated)
#   → simulate the rod under those currents against the wall → compare 3R, 3R*, 10R with it
#   (tip and contact-force errors); then the rod itself inverted for 4 mN on a short line (3 points,
#   from a 10R surrogate), with 3R, 3R*, 6R and 10R simulated under the rod's currents (each model's
#   contact-force error against the rod). About 30 s.
CX := configs/contact
CXOUT ?= build/contact

.PHONY: contact

contact: setup
	@mkdir -p $(CXOUT)
	$(MRICATH) actuate $(CX)/actuate_line.yaml -o $(CXOUT)/actuate.h5
	$(MRICATH) simulate $(CX)/simulate_rod.yaml -o $(CXOUT)/rod.h5 --set actuation.currents_csv=$(CXOUT)/actuate_currents.csv
	$(MRICATH) compare $(CX)/compare.yaml -o $(CXOUT)/compare.h5 --set measured=$(CXOUT)/rod.h5
	$(MRICATH) actuate $(CX)/actuate_rod.yaml -o $(CXOUT)/actuate_rod.h5
