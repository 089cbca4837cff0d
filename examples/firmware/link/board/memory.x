/* QEMU's mps2-an500 (Cortex-M7): ZBT SSRAM1 at 0 (code), ZBT SSRAM 2&3 at 0x2000_0000 (data).
   The closed loop (controller and plant) links here. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
