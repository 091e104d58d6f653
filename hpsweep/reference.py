"""Published values of the reference paper (docs/model.md §2; paper Tables 1 and 2).

Class D road at 45 km/h. BA in m/s², SWS and DTD in mm as printed.
"""

TABLE_1 = {  # charge pressure [Pa] -> (BA, SWS, DTD), damping scale 1
    7.0e6: (1.357, 31.36, 13.39),
    5.0e6: (1.800, 30.91, 14.01),
    3.0e6: (2.6727, 29.51, 16.54),
}
TABLE_2 = {  # damping scale [-] -> (BA, SWS, DTD), 7 MPa
    1.0: (1.357, 31.36, 13.39),
    2.0: (1.227, 25.61, 11.13),
    4.0: (1.202, 21.11, 9.772),
    6.0: (1.234, 19.04, 9.382),
}
