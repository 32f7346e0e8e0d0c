/* Raspberry Pi Pico: RP2040 with 2 MiB of QSPI flash (W25Q16JV) and 264 KiB
 * of SRAM. The first 256 bytes of flash hold the second-stage boot loader
 * (embassy-rp's default for the W25Q080 family, which the W25Q16JV answers).
 * The last 4 KiB sector is kept for the persistent parameters: no code or
 * data is ever linked there, so writing it cannot touch the firmware. */
MEMORY {
    BOOT2  : ORIGIN = 0x10000000, LENGTH = 0x100
    FLASH  : ORIGIN = 0x10000100, LENGTH = 2048K - 0x100 - 4K
    PARAMS : ORIGIN = 0x101FF000, LENGTH = 4K
    /* The four striped banks; SRAM4 and SRAM5 (4 KiB each) are left out. */
    RAM    : ORIGIN = 0x20000000, LENGTH = 256K
}
