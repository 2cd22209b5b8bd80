"""Investigation (not a test): S_f of the Table 1 cases under other spectral conventions.

    scripts/bench bench/spectral_conventions.py

Prints the table of docs/reproduction.md, "S_f of nonlinear IBC: which spectral convention?".
"""
import numpy as np
from scipy.ndimage import uniform_filter1d
from shake_table_studies.campaign import kobe_ns_path
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
from metrics.scores import similarity
rec = str(kobe_ns_path())
dt=0.001
def sf(r, y, conv):
    n = r.size
    w = np.ones(n)
    if conv == 'hann': w = np.hanning(n)
    f = np.fft.rfftfreq(n, dt); A = np.abs(np.fft.rfft(r*w))*dt; B = np.abs(np.fft.rfft(y*w))*dt
    band = (f>=0.01)&(f<=20)
    if conv.startswith('smooth'):
        width = float(conv[6:]); k = max(1, int(round(width/(f[1]-f[0]))))
        A = uniform_filter1d(A, k); B = uniform_filter1d(B, k)
    if conv.startswith('log'):
        npts = int(conv[3:]); g = np.logspace(np.log10(0.01), np.log10(20), npts)
        A = np.interp(g, f, A); B = np.interp(g, f, B); return similarity(np.sum((A-B)**2), np.sum(A**2))
    return similarity(np.sum((A[band]-B[band])**2), np.sum(A[band]**2))
convs = ['plain','hann','smooth0.1','smooth0.5','smooth1.0','log200','log1000']
print('| case | paper S_f / S_t | ' + ' | '.join(convs) + ' |')
paper = {(0.5,'linear','ibc'):(99.97,99.44),(0.5,'nonlinear','ibc'):(81.73,78.86),(0.5,'nonlinear','nsbc'):(99.83,99.48),(0.8,'nonlinear','ibc'):(71.78,73.90),(1.0,'nonlinear','ibc'):(67.86,72.23),(1.0,'nonlinear','nsbc'):(99.88,99.74)}
for (amp, st, ct), p in paper.items():
    r = simulate(Case(record=rec, amplitude=amp, structure=st, controller=ct, window=(0,40)))
    vals = [sf(r.reference, r.acceleration, c) for c in convs]
    print(f'| {int(amp*100)} % {st} {ct.upper()} (S_t {r.scores.s_t:.2f}) | {p[0]:.2f} / {p[1]:.2f} | ' + ' | '.join(f'{v:.2f}' for v in vals) + ' |', flush=True)
