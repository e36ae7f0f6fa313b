// Block-RAM banks (Fast Reactive Grasping section III-C-2, Fig. 4; design.md section 5; `sim::bram`).
//
// A bank is PLANES planes of DEPTH bytes (H x W, 6,336 B at 88x72). Each plane is its own
// simple dual-port memory (`bram_plane`, inferred as block RAM: 2 RAMB36 per 6,336 B plane):
// one read port per plane (the bank's read buses, one per convolution lane) sharing one
// address, and one write port per plane sharing the bank's write address and write bus. A
// plane's read enable selects whether its output register loads: a plane that is not read
// keeps its last value, like the simulator's merge of the planes read into `dout`.
//
// Reads are synchronous: the address presented in a cycle is latched at the clock edge and
// its data sit on `dout` during the next cycle. No unit reads and writes one address of a
// plane in the same cycle (the simulator panics on it), so the read-during-write mode does
// not matter.

module bram_plane #(
    parameter DEPTH = 6336,
    parameter AW = 13
) (
    input  wire          clk,
    input  wire          re,
    input  wire [AW-1:0] raddr,
    output reg  [7:0]    dout,
    input  wire          we,
    input  wire [AW-1:0] waddr,
    input  wire [7:0]    din
);
    (* ram_style = "block" *) reg [7:0] mem [0:DEPTH-1];

    always @(posedge clk) begin
        if (we) mem[waddr] <= din;
    end

    always @(posedge clk) begin
        if (re) dout <= mem[raddr];
    end
endmodule

module bram_bank #(
    parameter PLANES = 12,
    parameter DEPTH = 6336,
    parameter AW = 13
) (
    input  wire                clk,
    input  wire [PLANES-1:0]   re,
    input  wire [AW-1:0]       raddr,
    output wire [8*PLANES-1:0] dout,
    input  wire [PLANES-1:0]   we,
    input  wire [AW-1:0]       waddr,
    input  wire [8*PLANES-1:0] din
);
    genvar p;
    generate
        for (p = 0; p < PLANES; p = p + 1) begin : g_plane
            bram_plane #(.DEPTH(DEPTH), .AW(AW)) u_plane (
                .clk(clk),
                .re(re[p]),
                .raddr(raddr),
                .dout(dout[8*p +: 8]),
                .we(we[p]),
                .waddr(waddr),
                .din(din[8*p +: 8])
            );
        end
    endgenerate
endmodule
