"""The paper's reference numbers (Enokida, Ikago & Kajiwara 2022), S_f / S_t in %, keyed by case."""

from __future__ import annotations

#: Table 1, numerical simulation: (amplitude, structure, controller) -> (S_f, S_t).
TABLE1 = {
    (0.5, 'linear', 'ibc'): (99.97, 99.44), (0.5, 'nonlinear', 'ibc'): (81.73, 78.86),
    (0.5, 'nonlinear', 'nsbc'): (99.83, 99.48),
    (0.8, 'linear', 'ibc'): (99.99, 99.57), (0.8, 'nonlinear', 'ibc'): (71.78, 73.90),
    (0.8, 'nonlinear', 'nsbc'): (99.87, 99.69),
    (1.0, 'linear', 'ibc'): (99.99, 99.60), (1.0, 'nonlinear', 'ibc'): (67.86, 72.23),
    (1.0, 'nonlinear', 'nsbc'): (99.88, 99.74),
}
#: Table 2, numerically disturbed experiments.
TABLE2 = {
    (0.5, 'linear', 'ibc'): (99.68, 98.77), (0.5, 'nonlinear', 'ibc'): (87.03, 78.86),
    (0.5, 'nonlinear', 'nsbc'): (97.83, 94.53),
    (0.8, 'linear', 'ibc'): (99.67, 99.11), (0.8, 'nonlinear', 'ibc'): (79.78, 71.18),
    (0.8, 'nonlinear', 'nsbc'): (97.87, 94.59),
    (1.0, 'linear', 'ibc'): (99.63, 99.18), (1.0, 'nonlinear', 'ibc'): (76.45, 67.91),
    (1.0, 'nonlinear', 'nsbc'): (98.75, 96.73),
}
#: Table 3, actual steel structure: (amplitude, 'actual', controller) -> (S_f, S_t).
TABLE3 = {(0.5, 'actual', 'ibc'): (77.98, 61.18), (0.5, 'actual', 'nsbc'): (99.73, 97.40),
          (0.8, 'actual', 'nsbc'): (99.76, 96.90)}
TABLES = {'table1': TABLE1, 'table2': TABLE2, 'table3': TABLE3}
