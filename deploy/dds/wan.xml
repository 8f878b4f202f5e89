<!-- WAN: no multicast; unicast discovery to every host of the test.
     Replace the interface address (this host) and the peers (all hosts). -->
<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="10.211.0.2"/></Interfaces>
    <AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    <Peers><Peer Address="10.211.0.1"/><Peer Address="10.211.0.2"/><Peer Address="10.211.0.3"/></Peers></Discovery>
  <Internal><SocketReceiveBufferSize min="8MB"/></Internal>
</Domain></CycloneDDS>
