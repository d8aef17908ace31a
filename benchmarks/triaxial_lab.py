"""The laboratory data the triaxial calibration and validation compare against: one owner
(`calibrate_triaxial` and `validation_triaxial` import them).

Sun, Indraratna & Nimbalkar (2016), UOW cyclic triaxial tests on fresh latite basalt ballast
(ballast.md 3.4, the digitised table, +-0.3 % strain), keyed (sigma3' [kPa], q_max [kPa],
f [Hz]), q_min 45 kPa; Tennakoon & Indraratna (2014) for fouled ballast (ballast.md 4.2).
"""

#: permanent axial strain [%] at N = 10 and 100
LAB = {(60, 230, 5): (1.0, 2.5), (60, 230, 10): (1.0, 2.6), (60, 230, 20): (1.3, 3.5),
       (30, 230, 5): (1.9, 3.7), (10, 230, 5): (4.2, 7.3), (60, 370, 5): (3.3, 5.2),
       (60, 230, 40): (1.7, 3.9), (30, 230, 40): (1.8, 6.4)}
#: the curves [%] at N = LAB_CURVE_N of the conditions validated (issue 16 item 3)
LAB_CURVE_N = (1, 10, 100, 1000)
LAB_CURVE = {(60, 230, 5): (0.3, 1.0, 2.5, 3.4), (60, 230, 20): (0.3, 1.3, 3.5, 8.0),
             (30, 230, 5): (0.2, 1.9, 3.7, 4.8), (10, 230, 5): (1.3, 4.2, 7.3, 11.3),
             (60, 370, 5): (1.2, 3.3, 5.2, 6.4)}
#: ballast.md 3.4's fits over N = 1-1e3, eps_a = a + b ln N: (a [%], b [% per ln N])
LAB_FIT = {(60, 230, 5): (0.43, 0.420), (60, 230, 10): (-0.04, 0.548),
           (30, 230, 5): (0.45, 0.651), (60, 370, 5): (1.68, 0.728),
           (10, 230, 5): (0.87, 1.431)}
#: Tennakoon & Indraratna (2014), clay-fouled ballast, sigma3' 10 kPa, q 230 kPa, 20 Hz
#: (ballast.md 4.2): VCI [%] -> strain ratio to clean at N = 100 from the ln N fits over
#: N = 1-1e3 (VCI 10 has no fit: its ratio at N = 1e3 from the digitised table, 12.5 / 9.8)
FOULING_CONDITION = (10e3, 45e3, 230e3, 20.0)
FOULING = {0: 1.0, 10: 12.5 / 9.8, 25: (4.86 + 1.394 * 4.6052) / (2.44 + 0.994 * 4.6052),
           50: (6.22 + 1.425 * 4.6052) / (2.44 + 0.994 * 4.6052)}
#: published resilient modulus of fresh ballast [Pa]: 150-300 MPa rising with sigma3'
#: (Aursudkij, McDowell & Collop 2009, sigma3' 10-60 kPa); 210-350 MPa from the UOW 1 Hz
#: loops (dem-triaxial.md 3); the pass band of dem-triaxial.md: 150-350 MPa
MODULUS_BAND = (150e6, 350e6)


def lab_key(sigma3, q_max, f):
    """The key of a condition given in SI units (sigma3', q_max [Pa], f [Hz])."""
    return (round(sigma3 / 1e3), round(q_max / 1e3), round(f))
