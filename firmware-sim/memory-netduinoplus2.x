/* Netduino Plus 2 (STM32F405RG), as emulated by qemu-system-arm -machine netduinoplus2:
   1 MiB of flash at 0x08000000 and the 128 KiB of main SRAM at 0x20000000 (the 64 KiB CCM
   is left out: it is not reachable by DMA and cortex-m-rt does not place data there). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
