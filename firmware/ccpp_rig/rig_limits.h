/* Generated from ccpp_cosim/hw/limits.json by python -m ccpp_cosim.hw.limits:
 * do not edit. The rig's limits (PROTOCOL.md, limits table). */
#ifndef RIG_LIMITS_H
#define RIG_LIMITS_H

/* COMMAND amplifier reference (0-10 V) [mV] */
#define RIG_V_REF_MV_MIN (0UL)
#define RIG_V_REF_MV_MAX (10000UL)
/* COMMAND actuator pulse rate: 10 000 pulse/s, the firmware's 20 kHz step timer (one pulse per two ticks) [0.001 pulse/s] */
#define RIG_PULSE_RATE_MPPS_MIN (0UL)
#define RIG_PULSE_RATE_MPPS_MAX (10000000UL)
/* COMMAND host communication step (1 us to 1 s) [us] */
#define RIG_DT_US_MIN (1UL)
#define RIG_DT_US_MAX (1000000UL)
/* HELLO watchdog time; outside: NACK BAD_VALUE, the HELLO is not applied [ms] */
#define RIG_WATCHDOG_MS_MIN (20UL)
#define RIG_WATCHDOG_MS_MAX (10000UL)
/* payload of any frame (250-byte frame less header and CRC); a longer frame is dropped as a framing error [bytes] */
#define RIG_PAYLOAD_BYTES_MIN (0UL)
#define RIG_PAYLOAD_BYTES_MAX (243UL)
/* TELEMETRY Hall speed the host accepts (+-20 000 rpm) [0.01 rpm] */
#define RIG_HALL_CENTI_RPM_MIN (-2000000L)
#define RIG_HALL_CENTI_RPM_MAX (2000000L)
/* TELEMETRY potentiometer voltage the host accepts (0-10 V pots) [mV] */
#define RIG_V_POT_MV_MIN (0UL)
#define RIG_V_POT_MV_MAX (10000UL)
/* stall check armed while the drive is enabled with a reference above this [mV] */
#define RIG_STALL_V_REF_MV (500UL)
/* start-up grace: time from arming the stall check to the first Hall edge [ms] */
#define RIG_STALL_GRACE_MS (1000UL)
/* longest time between Hall edges while the stall check is armed [ms] */
#define RIG_STALL_EDGE_MS (800UL)
/* Hall edges per revolution (3 sensors x 2 edges x 6 pole pairs) [1] */
#define RIG_HALL_EDGES_PER_REV (36UL)

#endif
