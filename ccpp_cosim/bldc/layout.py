"""Index layout of the arrays the compiled kernels share with :class:`BldcMotor`.

The kernels take four float64 arrays: parameters ``p``, inputs ``u``, state ``x`` (advanced in
place) and outputs ``y`` (written at the end of each call). Module-level integers are compile-time
constants to numba.
"""

# parameters p[...]
P_R = 0            # phase resistance [Ohm]
P_L = 1            # phase inductance [H]
P_KE = 2           # line-to-line back-EMF constant [V.s/rad]
P_KT = 3           # line-to-line torque constant [N.m/A]
P_J = 4            # inertia [kg.m2]
P_PP = 5           # pole pairs [1]
P_B = 6            # viscous friction [N.m.s/rad]
P_TC = 7           # Coulomb friction [N.m]
P_VBUS = 8         # DC bus voltage [V]
P_IPEAK = 9        # amplifier current limit [A]
P_KREF = 10        # torque-mode gain [A/V]
P_KP = 11          # current PI proportional gain [1/A] (duty per ampere)
P_KI = 12          # current PI integral gain [1/(A.s)]
P_AMP = 13         # amplifier mode (0 voltage, 1 current)
P_H = 14           # maximum internal step [s]
P_KG = 15          # thesis first-order gain [1/s]
P_VFULL = 16       # reference of full duty / full speed demand [V]
P_HALL_TIMEOUT = 17  # Hall speed reads zero after this long without an edge [s]
P_LOCK = 18        # 1: rotor locked (locked-rotor test)
P_WC = 19          # current-loop crossover [rad/s]
N_P = 20

# inputs u[...]
U_VREF = 0         # amplifier reference [V]
U_ENABLE = 1       # 1 enabled, 0 all switches open
U_DIR = 2          # +1 / -1
U_TLOAD = 3        # load torque [N.m], positive opposes positive rotation
N_U = 4

# state x[...]
X_IA = 0           # phase currents [A]; the average and first-order modes keep the
X_IB = 1           #   equivalent DC current in X_IA and reconstruct the phases
X_IC = 2
X_OMEGA = 3        # mechanical speed [rad/s]
X_THETA = 4        # mechanical angle [rad], wrapped to [0, 2*pi)
X_INT = 5          # current PI integrator [1] (duty)
X_E_IN = 6         # electrical energy in at the phase terminals [J]
X_E_CU = 7         # copper loss [J]
X_E_LOAD = 8       # work done on the load [J]
X_E_FRIC = 9       # friction loss [J]
N_INTEGRATED = 10  # the entries above are integrated by RK4
X_T_EDGE = 10      # time of the last Hall edge [s] (-1: none yet)
X_EDGE_PERIOD = 11  # time between the last two Hall edges [s] (0: unknown)
X_EDGE_SIGN = 12   # direction of the last Hall edge (+1/-1)
X_TIME = 13        # time the state belongs to [s]
N_X = 14

# outputs y[...]
Y_TE = 0           # electromagnetic torque [N.m]
Y_VA = 1           # phase voltages (terminal minus star point) [V]
Y_VB = 2
Y_VC = 3
Y_EA = 4           # phase back-EMFs [V]
Y_EB = 5
Y_EC = 6
Y_IA = 7           # phase currents [A]
Y_IB = 8
Y_IC = 9
Y_HA = 10          # Hall states 0/1
Y_HB = 11
Y_HC = 12
Y_IDC = 13         # DC bus current [A]
Y_PELEC = 14       # electrical power from the bus [W]
Y_THETA_E = 15     # electrical angle [rad] in [0, 2*pi)
Y_HALL_SPEED = 16  # speed from Hall edges [rad/s]
Y_DUTY = 17        # PWM duty of the driven leg [1]
Y_VN = 18          # star-point voltage against the bus minus rail [V]
N_Y = 19
