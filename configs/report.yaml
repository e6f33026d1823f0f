# The demo report (make demo passes the artifact paths with --set).
title: mricath demo — PRB models of the MRI-actuated catheter against the sample experiment
measured: ../build/demo/shapes_measured.h5
calibrate: [../build/demo/params_3r.h5]
compare: ../build/demo/compare.h5
actuate: ../build/demo/actuate.h5
identify: ../build/demo/identified.h5
