function [omg_LB_B_a, v_EB_B_d_a] = Trajrate(t, h)
% Trajrate.m: the changes in the trajectory as function of the time t (and the time step h),
% used by Traj_sim.m during the simulation (guide 4.1.3 and Appendix E.1.7).
% Default: no changes (v_EB_B_d_a = 0: constant velocity seen from B; omg_LB_B_a = 0: the
% attitude follows L).

v_EB_B_d_a = [0,0,0]';

% Stamping: pitch oscillation, max 7°/s, 0.17 Hz
omg_LB_B_a_deg = [0 , 7*sin(0.17*2*pi*t) , 0 ]'; % oscillate in pitch

% Increase the forward speed with 2.1 m/s in the interval 100 to 110 seconds:
if t >= 100 & t < 110, v_EB_B_d_a = [0.21,0,0]'; end; % accelerate

% Converts the angular rate in deg/s to radians/s
omg_LB_B_a=rad(omg_LB_B_a_deg);

% (navlab test fixture: written from the user guide's section 4.1.3 and the fragment of
% Appendix E.1.7; CRLF line ends, a latin-1 comment)
