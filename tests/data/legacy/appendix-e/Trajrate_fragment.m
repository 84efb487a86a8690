% Converts the angular rate in deg/s to radians/s
omg_LB_B_a=rad(omg_LB_B_a_deg);
% (navlab test fixture: the Trajrate.m fragment the NavLab user guide (Nov 2003) prints at
% the end of Appendix E.1.6, where E.1.7 lost its heading and its first lines)
