/*
 * The uHand firmware for the Arduino Uno (ATmega328P, 16 MHz), without the Arduino core.
 * Flash: avrdude -p m328p -c arduino -P /dev/ttyACM0 -b 115200 -U flash:w:uhand.hex
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "app.h"
#include "config.h"
#include "hal_avr.h"

int main(void)
{
    static struct uh_app app;
    static struct uh_hal hal = {UH_TWI_TIMEOUT_US};
    static const struct uh_config cfg = {
        UH_MIN_DEG, UH_MAX_DEG, UH_INVERT_MASK, UH_WATCHDOG_DETACH, UH_WATCHDOG_MS,
        UH_OSC_HZ,  UH_PWM_HZ,  UH_PCA_ADDR,
    };
    MCUSR = 0;
    wdt_enable(WDTO_250MS); /* the MCU's own watchdog: a hung main loop resets the board */
    uh_avr_time_init();
    uh_avr_uart_init(UH_BAUD);
    uh_avr_twi_init(UH_TWI_HZ);
    sei();
    uh_app_init(&app, &hal, &cfg);
    for (;;) {
        wdt_reset();
        uh_app_poll(&app);
    }
}
