"""``python -m trip_exp.pretraining [-m] modality=rgb|hha|d profile=...``: pretrain a net."""

from .pretrain import _main

if __name__ == "__main__":
    _main()
