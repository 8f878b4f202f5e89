<!-- LAN: multicast discovery on the host's interface. Replace the address. -->
<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="192.168.1.10"/></Interfaces>
    <AllowMulticast>true</AllowMulticast></General>
  <Internal><SocketReceiveBufferSize min="8MB"/></Internal>
</Domain></CycloneDDS>
