"""The baseline of benchmarks/metrics.py: the same prediction and label files scored with
sklearn.metrics.precision_recall_curve (precision-recall only, no IoU, no objects).

    python benchmarks/sklearn_pr.py PRED_DIR DATA_ROOT
"""

import sys
from pathlib import Path

import numpy as np
import scipy.io
from sklearn.metrics import precision_recall_curve

pred_dir, root = Path(sys.argv[1]), Path(sys.argv[2])
probs, labels = [], []
for label_file in sorted(root.glob("*/labels/*_objects.mat")):
    seq = label_file.parents[1].name
    stem = label_file.name.removesuffix("_objects.mat")
    labels.append(scipy.io.loadmat(label_file)["binary_labels"].ravel())
    probs.append(np.load(pred_dir / seq / f"{stem}.npy").ravel())
precision, recall, _ = precision_recall_curve(np.concatenate(labels), np.concatenate(probs))
f1 = 2 * precision * recall / np.maximum(precision + recall, 1e-12)
print(f"{len(labels)} frames, max F1 {f1.max():.4f}")
