"""Baselines the paper compares TwoLIP with (Section 4.2).

:mod:`twolip.baselines.fcn` is the fully convolutional network trained by behavioural cloning;
it needs the optional PyTorch extra (``pip install 'twolip[fcn]'``).
"""
