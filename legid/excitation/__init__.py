"""Excitation design (``docs/excitation.md``): resting Fourier series per joint (``fourier``),
joint limits (``limits``), the optimized design of a limb (``design``), of a robot (``plan``),
its predicted standard errors (``prediction``), trajectory files (``trajectory_file``) and the
recorder's excitations for comparison (``reference``)."""
