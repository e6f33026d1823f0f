# Worked example, step 1: the "measured" shapes. Here a stand-in for a real experiment:
# the Cosserat rod of the two-segment catheter under the currents trajectory (for a real
# rig, run `mricath reconstruct` on your images instead).
catheter: catheter_two_segments.yaml
model: {type: rod, rod: {segments: 16, steps_per_segment: 4}}
actuation: {currents_csv: currents_two_sets.csv}
solver: {warm_start: true}
output: {n_samples: 41}
