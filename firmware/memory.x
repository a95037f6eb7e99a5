/* QEMU mps2-an386 (Cortex-M4 with FPU): 4 MiB of code memory and 4 MiB of
   RAM. The firmware reports what it uses of them; an STM32F405-class flight
   controller has 1 MiB of flash and 192 KiB of RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
