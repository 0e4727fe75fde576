# The paper's results-section claims (Section V of trip_hazard_ral2017.tex) as comparisons the
# report evaluates on paired per-seed differences and the same test frames
# (trip_exp/report/verdicts.py; the rules and their error rates: docs/evidence.md).
#
# a, b: approaches as <fusion>-<modality> (tripnet for TripNet), table I or II.
# kind:
#   greater  a beats b on `metric`; with several b, a beats each of them (the difference shown
#            is against the one with the highest point estimate, chosen once)
#   approx   a - b on `metric` is about `value` points (F1 etc. in percent), within `band`
#   mean_greater  the mean over the pairs (a[i], b[i]) of a[i] - b[i] is above 0
#   wins     a beats b on at least `count` of the five metrics
#
# The equivalence margin (TOST) of every greater and mean_greater claim: one rule, fixed before
# any data was looked at; no claim may set its own.
margin: 1.5
margin_reason: >-
  The paper's smallest claimed difference: Late Proportional Fusion's Trip IOU lead over the
  other fusions, 1.5 points (Table I, Section V-B). A difference smaller than the smallest
  one the paper itself calls an improvement is not one its claims can rest on, so "equivalent"
  means |difference| < 1.5 points with 90 % confidence.
claims:
  - id: fusion_beats_single
    section: V-A
    words: "the best fusion approach (Late Proportional Fusion of RGB and HHA images) outperforms the three single modality approaches (RGB, HHA and Depth)"
    kind: greater
    table: I
    metric: f1
    a: late_prop-hha
    b: [none-rgb, none-hha, none-d]
  - id: late_prop_beats_fusions_f1
    section: V-B
    words: "Of the fusion approaches, the Late Proportional outperforms the Early, Mid, and Late Overlay Fusion approaches"
    kind: greater
    table: I
    metric: f1
    a: late_prop-hha
    b: [early-hha, mid-hha, late_overlay-hha]
  - id: late_prop_beats_fusions_iou
    section: V-B
    words: "Late Proportional Fusion achieves the highest trip IOU"
    kind: greater
    table: I
    metric: trip_iou
    a: late_prop-hha
    b: [early-hha, mid-hha, late_overlay-hha]
  - id: hha_beats_depth_alone
    section: V-C
    words: "the improvements from using HHA encoded images over raw depth images ... for single modality approaches"
    kind: greater
    table: I
    metric: f1
    a: none-hha
    b: [none-d]
  - id: hha_beats_depth_in_fusion
    section: V-C
    words: "HHA encoded images are superior to raw depth images ... and when used in fusion"
    kind: mean_greater
    table: I
    metric: f1
    a: [early-hha, mid-hha, late_overlay-hha, late_prop-hha]
    b: [early-d, mid-d, late_overlay-d, late_prop-d]
  - id: colour_beats_depth_and_hha
    section: V-D
    words: "the trip detector trained on colour information (using RGB images) outperforms the detectors trained on depth information (raw depth images and HHA images)"
    kind: greater
    table: I
    metric: f1
    a: none-rgb
    b: [none-d, none-hha]
  - id: fusion_gain_over_colour
    section: V-A
    words: "the performance boosts from modality fusion are not as significant as some might expect (54.8 against 50.8 F1)"
    kind: approx
    table: I
    metric: f1
    a: late_prop-hha
    b: [none-rgb]
    value: 4.0
    # What "not as significant as some might expect" allows: a gain above 0 and at most twice
    # the paper's 4 points. Supported when the 90 % interval lies inside (an equivalence test,
    # not "the interval happens to contain 4", which a wide interval always would),
    # contradicted when the 95 % interval lies wholly outside, inconclusive otherwise.
    band: [0.0, 8.0]
  - id: late_prop_hha_best_f1
    section: VI
    words: "Of the 11 approaches tested, it achieved the highest F1-score"
    kind: greater
    table: I
    metric: f1
    a: late_prop-hha
    b: [none-d, none-hha, none-rgb, early-d, early-hha, late_overlay-d, late_overlay-hha, mid-d, mid-hha, late_prop-d]
  - id: late_prop_hha_best_iou
    section: VI
    words: "Of the 11 approaches tested, it achieved the highest ... Trip IOU"
    kind: greater
    table: I
    metric: trip_iou
    a: late_prop-hha
    b: [none-d, none-hha, none-rgb, early-d, early-hha, late_overlay-d, late_overlay-hha, mid-d, mid-hha, late_prop-d]
  - id: colour_fcn_beats_tripnet
    section: V-F
    words: "Improved performance in 4 of 5 metrics over an earlier prototype using an updated network with colour information only"
    kind: wins
    table: II
    a: none-rgb
    b: [tripnet]
    count: 4
