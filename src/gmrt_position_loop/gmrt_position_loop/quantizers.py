"""The servo computer's DAC and the encoder it reads: defined in :mod:`gmrt_common.quantizers`
(the plant's encoder and the servo computer share them; the old import path stays valid)."""
from gmrt_common.quantizers import dac, encoder, encoder_lsb

__all__ = ['dac', 'encoder', 'encoder_lsb']
