"""Training code for the shipped ONNX models (needs the ``train`` extra: torch==2.13.0, onnxscript).

Nothing at run time imports this package: ``pointcog.detect``, ``pointcog.gesture`` and
``pointcog.models`` only need onnxruntime. The training / held-out datasets come from
``pointcog dataset --sampler people-train*|people-held-out`` (the mannequin's ``train*|held-out`` for
the first release); ``detector``, ``refine``, ``gesture`` and ``direction`` train and export the nets
(``pointcog train detector|refiner|gesture|direction``), ``release`` copies them into assets/models and
writes manifest.json with the figures measured on the held-out set (the exact commands, seeds and
times of the shipped models are in that manifest).
"""
