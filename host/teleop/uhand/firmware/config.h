/*
 * Build-time settings of the AVR firmware; each can be overridden on the make command line,
 * e.g. `make CONFIG='-DUH_OSC_HZ=26100000UL -DUH_INVERT_MASK=0x1C'`.
 */
#ifndef UH_CONFIG_H
#define UH_CONFIG_H

#define UH_BAUD 115200UL
#define UH_TWI_HZ 100000UL
#define UH_TWI_TIMEOUT_US 2000u /* a transaction step that takes longer is a bus error */

#ifndef UH_OSC_HZ
#define UH_OSC_HZ 25000000UL /* PCA9685 oscillator calibration (nominal 25 MHz) */
#endif
#ifndef UH_PWM_HZ
#define UH_PWM_HZ 50u
#endif
#ifndef UH_PCA_ADDR
#define UH_PCA_ADDR 0x40u
#endif
#ifndef UH_WATCHDOG_MS
#define UH_WATCHDOG_MS 2000u
#endif
#ifndef UH_WATCHDOG_DETACH
#define UH_WATCHDOG_DETACH 0u /* 0: hold the last pulses, 1: switch the outputs off */
#endif
#ifndef UH_INVERT_MASK
#define UH_INVERT_MASK 0x00u /* bit n: channel n mounted mirrored */
#endif

/* Stock uHand limits, degrees: thumb, index, middle, ring, little, wrist. */
#define UH_MIN_DEG {0u, 0u, 0u, 25u, 0u, 0u}
#define UH_MAX_DEG {82u, 180u, 180u, 180u, 180u, 180u}

#endif
